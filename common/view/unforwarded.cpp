#include "view/unforwarded.hpp"

namespace tsmpc::view {

std::optional<std::string> Unforwarded::report(const std::string& topic, uint64_t foreign, uint64_t lost,
                                               uint64_t failures, const char* foreign_means) {
  if (foreign == foreign_ && lost == lost_ && failures == failures_) return std::nullopt;
  foreign_ = foreign;
  lost_ = lost;
  failures_ = failures;
  return topic + ": " + std::to_string(foreign) + " samples of writers not admitted (" + foreign_means + "), " +
         std::to_string(lost) + " lost before the bridge (best effort), " + std::to_string(failures) +
         " not serialisable";
}

}  // namespace tsmpc::view
