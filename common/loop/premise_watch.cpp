#include "loop/premise_watch.hpp"

#include <string>

namespace tsmpc::loop {

void PremiseWatch::observe(uint32_t step, bool outside, const std::array<double, 2>& theta, Reporter& r) {
  if (outside && !outside_since_) {
    outside_since_ = step;
    r.event(tsmpc::msg::RunEventKind::EVENT_OUTSIDE_REGION, step,
            "premises left their bounds (clamped from here): theta = [" + std::to_string(theta[0]) + ", " +
                std::to_string(theta[1]) + "]");
  } else if (!outside && outside_since_) {
    r.event(tsmpc::msg::RunEventKind::EVENT_OUTSIDE_REGION, step,
            "premises back within their bounds after " + std::to_string(step - *outside_since_) +
                " steps outside (from step " + std::to_string(*outside_since_) + ")");
    outside_since_.reset();
  }
}

}  // namespace tsmpc::loop
