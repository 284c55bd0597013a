#include "loop/reporter.hpp"

namespace tsmpc::loop {

const char* to_string(Level level) {
  switch (level) {
    case Level::info: return "info";
    case Level::warn: return "warn";
    case Level::error: return "error";
  }
  return "?";
}

}  // namespace tsmpc::loop
