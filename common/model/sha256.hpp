#pragma once
// SHA-256 through OpenSSL's libcrypto (already linked through Fast DDS security): a run will
// record the digest of its model file's text next to the text.
#include <string>
#include <string_view>

namespace tsmpc::model {

/// Lower-case hex digest of `text`'s bytes.
std::string sha256_hex(std::string_view text);

}  // namespace tsmpc::model
