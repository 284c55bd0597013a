#pragma once
// The recorder's end-of-run summary: final tracking error, rise/settling time and overshoot per
// axis over the last reference segment, QP solve time median/p99 (the indexes: common/metrics).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace tsmpc::loop {

// Per-step path (docs/architecture.md): no method; the recorder's, off the loop (state() grows the
// per-step arrays).
class RunSummary {
 public:
  // A recorded plant state: y = (x0, x2, x4) = (phi, theta, psi).
  void state(uint32_t step, const std::array<double, 6>& x, const std::array<double, 3>& y_des);
  void solve(double us) { solve_us_.push_back(us); }
  // The summary's log lines (none before a state); steps never received are gaps.
  std::vector<std::string> lines(double Ts) const;

 private:
  std::vector<std::array<double, 3>> y_, ydes_;  // index = step
  std::vector<double> solve_us_;
  uint64_t n_state_ = 0;
};

}  // namespace tsmpc::loop
