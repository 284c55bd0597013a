#include "mcap/replay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <variant>
#include <vector>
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

// Each sample's time (ns since the epoch, as log_ns) by `pace`; never decreasing, so the
// samples keep their recorded order.
std::vector<std::int64_t> sample_times(const RunSamples& run, Pace pace) {
  std::vector<std::int64_t> t(run.samples.size());
  std::int64_t last = run.info_ns;
  for (std::size_t i = 0; i < run.samples.size(); ++i) {
    const auto& s = run.samples[i];
    if (pace == Pace::recorded) {
      t[i] = s.log_ns;
      continue;
    }
    const auto step = std::visit([](const auto& m) -> std::optional<std::uint32_t> {
      if constexpr (requires { m.step(); }) return static_cast<std::uint32_t>(m.step());
      else return std::nullopt;
    }, s.sample);
    if (step) last = std::max(last, run.info_ns + static_cast<std::int64_t>(std::llround(*step * run.ts * 1e9)));
    t[i] = last;
  }
  return t;
}

ReplayPlan plan_replay(const RunSamples& run, double rate, double from_s, Pace pace) {
  if (!std::isfinite(rate) || rate <= 0) throw std::invalid_argument("--rate " + num(rate) + ": must be > 0");
  if (!std::isfinite(from_s) || from_s < 0)
    throw std::invalid_argument("--from " + num(from_s) + ": must be >= 0 s");
  if (pace == Pace::steps && !(run.ts > 0)) throw std::invalid_argument("--pace steps: the run has no sample time");
  ReplayPlan p;
  p.from_ns = static_cast<std::int64_t>(std::llround(from_s * 1e9));
  const std::int64_t start = run.info_ns + p.from_ns;
  const auto t = sample_times(run, pace);
  if (run.samples.empty() || t.back() < start)
    throw std::invalid_argument("--from " + num(from_s) + ": past the run's last sample (" +
                                num(run.samples.empty() ? 0.0 : static_cast<double>(t.back() - run.info_ns) * 1e-9) +
                                " s)");
  for (std::size_t i = 0; i < run.samples.size(); ++i) {
    if (t[i] < start && std::holds_alternative<msg::ControllerConfig>(run.samples[i].sample)) {
      p.order.push_back(i);
      p.due_ns.push_back(0);
      p.at_ns.push_back(start);
    }
  }
  for (std::size_t i = 0; i < run.samples.size(); ++i) {
    if (t[i] < start) continue;
    p.order.push_back(i);
    p.due_ns.push_back(static_cast<std::int64_t>(std::llround(static_cast<double>(t[i] - start) / rate)));
    p.at_ns.push_back(t[i]);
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
