#pragma once
// Internal to tsmpc_model: how a refusal travels inside the library, as std::invalid_argument
// "KEY: what". Model and the file reader put the source in front and throw ModelError.
#include <stdexcept>
#include <string>

namespace tsmpc::model::detail {

[[noreturn]] inline void fail(const std::string& key, const std::string& what) {
  throw std::invalid_argument(key + ": " + what);
}

}  // namespace tsmpc::model::detail
