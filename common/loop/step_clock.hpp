#pragma once
// The plant's step clock: which command is applied at each step, when, and what counts as a
// miss, a late sample or a fault. The integration (control::CvodePlant) and the writer sit
// behind Plant; time is passed in.
//
// Lockstep: state k is published, u(k) awaited; when it arrives it is applied and state k+1
// published at once. No u(k) within the step timeout is a fault (the run ends).
// Realtime: state k is due at tick k = start + k P, and P must equal the scenario's Ts (the
// controllers are discretised at Ts). u(k) is applied as soon as it arrives; without it by tick
// k+1 the last command applied is held (a deadline miss); a command for a step already closed is
// counted late and never applied (LateCommand::never_applied). The plant never waits longer, so
// it runs in real time.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include "control/types.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::loop {

// What a realtime command for a step already closed becomes: counted late either way; with
// held_if_newer it is also held from then on if newer than the command held (the alternative the
// network study compares, docs/network.md).
enum class LateCommand { never_applied, held_if_newer };

class StepClock {
 public:
  class Plant {
   public:
    virtual ~Plant() = default;
    // Per-step path: yes (both).
    virtual void publish(uint32_t k) = 0;            // writes state k
    virtual void apply(const control::InputVec& u) = 0;  // integrates one Ts with u held
  };
  struct Config {
    bool realtime = false;
    uint32_t steps = 0;
    std::string run_id;  // commands of another run are refused
    Clock::duration period{};       // realtime: the tick
    double step_timeout_s = 10.0;   // lockstep: the wait for u(k) before a fault
    control::InputVec u0;            // held until the first command arrives (the model's inputs)
    std::string topic = "command";  // the topic refusals name
    LateCommand late = LateCommand::never_applied;  // realtime: a command for a closed step
  };
  struct Counts {
    uint64_t late = 0;      // realtime: commands that arrived after their period
    uint64_t missed = 0;    // realtime: periods without u(k) (the latest held)
    uint64_t degraded = 0;  // applied commands flagged degraded by the blender
    uint64_t on_time = 0;   // u(k) applied at step k
    uint64_t overruns = 0;  // realtime: states published more than P/2 after their tick
  };

  // Not thread-safe: the receive thread and the service thread call it under one lock.
  // Every method below says whether it runs on the per-step path (docs/architecture.md); those
  // that do allocate nothing on the on-time path (a refusal, a late sample, a miss or a fault is
  // reported, which does), as tests/loop/test_no_allocation.cpp checks.

  // Per-step path: no.
  StepClock(Config cfg, Plant& plant, Reporter& rep);
  // Realtime: the tick must be the scenario's Ts (a different one would be a model mismatch).
  // Per-step path: no.
  static bool period_fits(double period_s, double ts) { return std::abs(period_s - ts) <= 1e-9 * std::max(1.0, ts); }

  // The run starts now (tick 0); lockstep publishes state 0. Per-step path: no.
  void start(Clock::time_point now);
  // One command as it arrived, with the reason it is malformed, if it is (tdds::invalid): u(k) is
  // kept for step k, once; a late one (realtime, step < k) is counted (and held if newer, with
  // LateCommand::held_if_newer); the rest are refused. Per-step path: yes.
  void command(const tsmpc::msg::Command& c, const std::optional<std::string>& invalid = std::nullopt);

  // Lockstep, after the commands of one delivery: applies u(k) if it came and publishes state
  // k+1. True when that ended the run. Per-step path: yes.
  bool lockstep_step(Clock::time_point now);
  // Lockstep: the time by which u(k) must arrive; nullopt once the run is over, or when it just
  // passed (a fault: logged and reported). Per-step path: yes.
  std::optional<Clock::time_point> lockstep_due(Clock::time_point now);

  // Realtime, with the commands taken on the receive thread and the service thread waking once
  // per period (both under one lock, as lockstep):
  // - realtime_command(), after the commands of one delivery: u(k) of the open period (state k
  //   published, period not ended) is applied at once. True when that ended the run.
  // - realtime_due(): when the service thread wakes next: the end of the open period, else the
  //   next tick; nullopt once the run is over.
  // - realtime_tick(now), at that time: ends an open period whose u(k) never came (a miss, the
  //   latest command held), then publishes the state of the tick that came.
  // Per-step path: yes (all three).
  bool realtime_command();
  std::optional<Clock::time_point> realtime_due() const;
  void realtime_tick(Clock::time_point now);

  // Per-step path: yes (running, step); the others are read at the run's end (no).
  bool running() const { return k_ < cfg_.steps && !fault_; }
  uint32_t step() const { return k_; }  // steps run (the state being awaited)
  bool fault() const { return fault_; }
  const Counts& counts() const { return n_; }
  Clock::time_point started() const { return start_; }
  std::optional<uint32_t> latest_step() const { return latest_step_; }
  const control::InputVec& latest() const { return u_latest_; }

 private:
  // Realtime: tick k and the end of its period.
  Clock::time_point tick() const { return start_ + static_cast<int64_t>(k_) * cfg_.period; }
  Clock::time_point period_end() const { return tick() + cfg_.period; }
  // Realtime: publishes state k (an overrun if more than P/2 after its tick); opens its period.
  void open_period(Clock::time_point now);
  // Realtime: applies u(k), or holds the latest command (a miss); closes the period.
  void close_period();
  void refuse(uint32_t step, const std::string& reason) { rep_.refuse(cfg_.topic.c_str(), step, reason); }

  Config cfg_;
  Plant& plant_;
  Reporter& rep_;
  uint32_t k_ = 0;
  bool fault_ = false;
  bool open_ = false;  // realtime: state k published, its period not ended
  Clock::time_point start_{};
  Clock::time_point last_progress_{};  // lockstep: the last step applied (or the start)
  std::optional<control::InputVec> u_k_;    // u(k), when it came
  control::InputVec u_latest_;              // realtime: the command held on a miss (u0 before any)
  std::optional<uint32_t> latest_step_; // its step (none: u0)
  Counts n_;
};

}  // namespace tsmpc::loop
