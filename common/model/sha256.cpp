#include "model/sha256.hpp"

#include <openssl/sha.h>

#include <array>

namespace tsmpc::model {

std::string sha256_hex(std::string_view text) {
  std::array<unsigned char, SHA256_DIGEST_LENGTH> md{};
  SHA256(reinterpret_cast<const unsigned char*>(text.data()), text.size(), md.data());
  static constexpr char digits[] = "0123456789abcdef";
  std::string hex(2 * md.size(), '0');
  for (std::size_t i = 0; i < md.size(); ++i) {
    hex[2 * i] = digits[md[i] >> 4];
    hex[2 * i + 1] = digits[md[i] & 0xf];
  }
  return hex;
}

}  // namespace tsmpc::model
