#pragma once
// The pace of a replay (tsmpc-replay): when each recorded sample is due, and how closely the
// replay kept to it. Time is the recorder's receive time (RunSamples: reconstructed as k * Ts
// for rows without one), counted from the run's start (RunSamples::info_ns).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mcap/run_samples.hpp"

namespace tsmpc::mcap {

struct ReplayPlan {
  std::vector<std::size_t> order;    // indices into RunSamples::samples, in publishing order
  std::vector<std::int64_t> due_ns;  // wall time after the pass's start at which order[i] is due
  std::vector<std::int64_t> at_ns;   // the recorded time order[i] stands for (the pass's start for the
                                     // configurations recorded before it), for pace_stats
  std::int64_t from_ns = 0;          // recorded time of the pass's start, after the run's start
};

// What a sample's time t is. recorded: when the recorder received it. steps: its step times the
// run's Ts (a sample without a step, a controller configuration, at the step before it), which
// is what a lockstep run stands for: its recorded pace is as fast as the machine ran the loop.
enum class Pace { recorded, steps };

// The samples of time t at or after `from_s` seconds into the run, due at (t - from) / rate; the
// controller configurations before from_s come first, due at 0 (a viewer needs the controllers
// in use). Throws std::invalid_argument naming the option: rate not finite and > 0, from_s
// negative, not finite or past the last sample.
ReplayPlan plan_replay(const RunSamples& run, double rate, double from_s, Pace pace = Pace::recorded);

// How a pass kept to its plan, from the recorded and the actual wall times of what it published.
struct PaceStats {
  std::size_t samples = 0;
  double recorded_s = 0;     // recorded time between the first and the last sample published
  double wall_s = 0;         // wall time between their publications
  double achieved_rate = 0;  // recorded_s / wall_s (0 when wall_s is 0)
  double lateness_median_ms = 0, lateness_p99_ms = 0, lateness_max_ms = 0;  // actual - due, nearest rank
};

// recorded_ns[i], due_ns[i], actual_ns[i]: the i-th published sample's recorded time, due and
// actual wall times (ns, any common origin per series).
PaceStats pace_stats(const std::vector<std::int64_t>& recorded_ns, const std::vector<std::int64_t>& due_ns,
                     const std::vector<std::int64_t>& actual_ns);

}  // namespace tsmpc::mcap
