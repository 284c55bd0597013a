#include "mcap/replay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace tsmpc::mcap {

namespace {
std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}
}  // namespace

ReplayPlan plan_replay(const RunSamples& run, double rate, double from_s) {
  if (!std::isfinite(rate) || rate <= 0) throw std::invalid_argument("--rate " + num(rate) + ": must be > 0");
  if (!std::isfinite(from_s) || from_s < 0)
    throw std::invalid_argument("--from " + num(from_s) + ": must be >= 0 s");
  ReplayPlan p;
  p.from_ns = static_cast<std::int64_t>(std::llround(from_s * 1e9));
  const std::int64_t start = run.info_ns + p.from_ns;
  if (run.samples.empty() || run.samples.back().log_ns < start)
    throw std::invalid_argument("--from " + num(from_s) + ": past the run's last sample (" +
                                num(run.samples.empty() ? 0.0 : static_cast<double>(run.samples.back().log_ns - run.info_ns) * 1e-9) +
                                " s)");
  for (std::size_t i = 0; i < run.samples.size(); ++i) {
    const auto& s = run.samples[i];
    if (s.log_ns < start && std::holds_alternative<msg::ControllerConfig>(s.sample)) {
      p.order.push_back(i);
      p.due_ns.push_back(0);
      p.at_ns.push_back(start);
    }
  }
  for (std::size_t i = 0; i < run.samples.size(); ++i) {
    const auto& s = run.samples[i];
    if (s.log_ns < start) continue;
    p.order.push_back(i);
    p.due_ns.push_back(static_cast<std::int64_t>(std::llround(static_cast<double>(s.log_ns - start) / rate)));
    p.at_ns.push_back(s.log_ns);
  }
  return p;
}

PaceStats pace_stats(const std::vector<std::int64_t>& recorded_ns, const std::vector<std::int64_t>& due_ns,
                     const std::vector<std::int64_t>& actual_ns) {
  if (recorded_ns.size() != due_ns.size() || due_ns.size() != actual_ns.size())
    throw std::invalid_argument("pace_stats: series of different lengths");
  PaceStats st;
  st.samples = actual_ns.size();
  if (st.samples == 0) return st;
  st.recorded_s = static_cast<double>(recorded_ns.back() - recorded_ns.front()) * 1e-9;
  st.wall_s = static_cast<double>(actual_ns.back() - actual_ns.front()) * 1e-9;
  st.achieved_rate = st.wall_s > 0 ? st.recorded_s / st.wall_s : 0.0;
  std::vector<double> late(st.samples);
  for (std::size_t i = 0; i < st.samples; ++i) late[i] = static_cast<double>(actual_ns[i] - due_ns[i]) * 1e-6;
  std::sort(late.begin(), late.end());
  // Nearest rank: the ceil(p n)-th smallest.
  const auto rank = [&](double q) {
    const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(st.samples)));
    return late[std::clamp<std::size_t>(k, 1, st.samples) - 1];
  };
  st.lateness_median_ms = rank(0.5);
  st.lateness_p99_ms = rank(0.99);
  st.lateness_max_ms = late.back();
  return st;
}

}  // namespace tsmpc::mcap
