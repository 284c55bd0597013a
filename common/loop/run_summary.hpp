#pragma once
// The recorder's end-of-run summary: final tracking error, rise/settling time and overshoot per
// axis over the last reference segment, QP solve time median/p99 (the indexes: common/metrics).
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "model/model.hpp"

namespace tsmpc::loop {

// Per-step path (docs/architecture.md): no method; the recorder's, off the loop (state() grows the
// per-step arrays).
class RunSummary {
 public:
  // The outputs y = C x of model m, named and in the units of its outputs.
  explicit RunSummary(const model::Model& m);
  // A recorded plant state (its x and y_des of the model's sizes: validated samples).
  void state(uint32_t step, const std::vector<double>& x, const std::vector<double>& y_des);
  void solve(double us) { solve_us_.push_back(us); }
  // The summary's log lines (none before a state); steps never received are gaps.
  std::vector<std::string> lines(double Ts) const;

 private:
  std::vector<std::string> names_, units_;
  Eigen::MatrixXd C_;
  std::vector<std::vector<double>> y_, ydes_;  // index = step
  std::vector<double> solve_us_;
  uint64_t n_state_ = 0;
};

}  // namespace tsmpc::loop
