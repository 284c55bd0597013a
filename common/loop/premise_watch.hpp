#pragma once
// The estimator's outside-the-premise-bounds events: one when the premises leave their bounds
// and one when they are back, never one per step (each membership sample carries its own
// `outside` flag, so a per-step event would only add a delivery per period to the recorder).
#include <cstdint>
#include <optional>

#include "control/types.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::loop {

class PremiseWatch {
 public:
  // The membership computed for `step`: reports an outside_region event on a transition.
  // Per-step path: yes; allocates nothing but a transition's report (test_no_allocation.cpp).
  void observe(uint32_t step, bool outside, const control::PremiseVec& theta, Reporter& r);
  // First step of the current stretch outside the bounds. Per-step path: no.
  std::optional<uint32_t> outside_since() const { return outside_since_; }

 private:
  std::optional<uint32_t> outside_since_;
};

}  // namespace tsmpc::loop
