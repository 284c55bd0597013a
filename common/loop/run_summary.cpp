#include "loop/run_summary.hpp"

#include <algorithm>
#include <cmath>
#include <exception>

#include <fmt/format.h>

#include "loop/arrays.hpp"
#include "metrics/indexes.hpp"

namespace tsmpc::loop {
RunSummary::RunSummary(const model::Model& m) : C_(m.C()) {
  for (const auto& o : m.outputs()) {
    names_.push_back(o.name);
    units_.push_back(o.unit);
  }
}

void RunSummary::state(uint32_t step, const std::vector<double>& x, const std::vector<double>& y_des) {
  ++n_state_;
  if (step >= 10000000) return;  // bounds the per-step arrays against a corrupt step number
  const std::vector<double> gap(names_.size(), NAN);
  if (y_.size() <= step) {
    y_.resize(step + 1, gap);
    ydes_.resize(step + 1, gap);
  }
  outputs_of(C_, x, y_[step]);
  ydes_[step] = y_des;
}

std::vector<std::string> RunSummary::lines(double Ts) const {
  std::vector<std::string> out;
  if (y_.empty() || n_state_ == 0) return out;
  const auto& axis = names_;
  const std::size_t last = y_.size() - 1, ny = names_.size();
  const bool one_unit = std::all_of(units_.begin(), units_.end(), [&](const std::string& u) { return u == units_[0]; });
  std::string err;
  for (std::size_t i = 0; i < ny; ++i)
    err += fmt::format(" {} {:.3e}{}", axis[i], ydes_[last][i] - y_[last][i], one_unit ? "" : " " + units_[i]);
  out.push_back(fmt::format("final tracking error (y_des - y at step {}):{}{}", last, err,
                            one_unit && ny > 0 ? " " + units_[0] : ""));
  for (std::size_t i = 0; i < ny; ++i) {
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
