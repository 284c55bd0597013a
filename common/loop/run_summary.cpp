#include "loop/run_summary.hpp"

#include <cmath>
#include <exception>

#include <fmt/format.h>

#include "metrics/indexes.hpp"

namespace tsmpc::loop {
void RunSummary::state(uint32_t step, const std::array<double, 6>& x, const std::array<double, 3>& y_des) {
  ++n_state_;
  if (step >= 10000000) return;  // bounds the per-step arrays against a corrupt step number
  if (y_.size() <= step) {
    y_.resize(step + 1, {NAN, NAN, NAN});
    ydes_.resize(step + 1, {NAN, NAN, NAN});
  }
  y_[step] = {x[0], x[2], x[4]};
  ydes_[step] = y_des;
}

std::vector<std::string> RunSummary::lines(double Ts) const {
  std::vector<std::string> out;
  if (y_.empty() || n_state_ == 0) return out;
  const char* axis[3] = {"phi", "theta", "psi"};
  const std::size_t last = y_.size() - 1;
  std::string err;
  for (int i = 0; i < 3; ++i) err += fmt::format(" {} {:.3e}", axis[i], ydes_[last][i] - y_[last][i]);
  out.push_back(fmt::format("final tracking error (y_des - y at step {}):{} rad", last, err));
  for (int i = 0; i < 3; ++i) {
    // Last reference segment: from the last change of y_des_i; indexes need every step of it.
    std::size_t from = last;
    while (from > 0 && ydes_[from - 1][i] == ydes_[last][i]) --from;
    std::vector<double> seg;
    bool gap = false;
    for (std::size_t k = from; k <= last; ++k) {
      gap = gap || std::isnan(y_[k][i]);
      seg.push_back(y_[k][i]);
    }
    const double y0 = from > 0 && !std::isnan(y_[from - 1][i]) ? y_[from - 1][i] : seg.front();
    if (gap || seg.size() < 2 || !(Ts > 0) || ydes_[last][i] == y0) {
      out.push_back(
          fmt::format("{}: step indexes not computed ({})", axis[i], gap ? "missing states" : "no step in the segment"));
      continue;
    }
    try {
      const auto si = tsmpc::metrics::step_indexes(seg, Ts, y0, ydes_[last][i]);
      out.push_back(fmt::format("{}: RT {:.3f} s{}, ST {:.3f} s{}, OV {:.2f} %, static error {:.3e} (step at {:.3f} s)", axis[i],
                           si.rise_time, si.rose ? "" : " (never rose)", si.settling_time,
                           si.settled ? "" : " (not settled)", si.overshoot_pct, si.static_error,
                           static_cast<double>(from) * Ts));
    } catch (const std::exception& e) {
      out.push_back(fmt::format("{}: step indexes not computed ({})", axis[i], e.what()));
    }
  }
  if (!solve_us_.empty()) {
    const auto sm = tsmpc::metrics::summarize(solve_us_);
    out.push_back(fmt::format("QP solve time: median {:.1f} us, p99 {:.1f} us, max {:.1f} us over {} solves", sm.median, sm.p99,
                         sm.max, sm.n));
  }
  return out;
}

}  // namespace tsmpc::loop
