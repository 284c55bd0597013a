#include "loop/premise_watch.hpp"

#include <string>

namespace tsmpc::loop {

void PremiseWatch::observe(uint32_t step, bool outside, const control::PremiseVec& theta, Reporter& r) {
  if (outside && !outside_since_) {
    outside_since_ = step;
    std::string values;
    for (Eigen::Index j = 0; j < theta.size(); ++j) values += (j ? ", " : "") + std::to_string(theta[j]);
    r.event(tsmpc::msg::RunEventKind::EVENT_OUTSIDE_REGION, step,
            "premises left their bounds (clamped from here): theta = [" + values + "]");
  } else if (!outside && outside_since_) {
    r.event(tsmpc::msg::RunEventKind::EVENT_OUTSIDE_REGION, step,
            "premises back within their bounds after " + std::to_string(step - *outside_since_) +
                " steps outside (from step " + std::to_string(*outside_since_) + ")");
    outside_since_.reset();
  }
}

}  // namespace tsmpc::loop
