#include "loop/completeness.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "control/types.hpp"

namespace tsmpc::loop {

Completeness::Completeness(int expect_workers, Clock::duration drain_timeout)
    : expect_workers_(static_cast<uint64_t>(std::max(expect_workers, 0))), drain_timeout_(drain_timeout) {}

void Completeness::config_seen(int region) {
  if (region < 0 || region >= static_cast<int>(config_region_.size())) return;
  const auto i = static_cast<std::size_t>(region);
  if (region >= 1 && region <= tsmpc::control::kRegions && !config_region_[i]) ++config_regions_;
  config_region_[i] = true;
}

bool Completeness::own_run(const std::string& id, const char* topic, uint32_t step, Reporter& r) const {
  if (id == run_) return true;
  r.refuse(topic, step, "run id '" + id + "' is not the recorded run " + run_);
  return false;
}

void Completeness::recorded(LoopTopic topic, uint32_t step) {
  switch (topic) {
    case LoopTopic::plant_state:
      ++n_.states;
      last_step_ = std::max<int64_t>(last_step_, step);
      break;
    case LoopTopic::membership: ++n_.memberships; break;
    case LoopTopic::local_control: ++n_.local_controls; break;
    case LoopTopic::command: ++n_.commands; break;
  }
}

void Completeness::event(const tsmpc::msg::RunEvent& e, bool genuine, Clock::time_point now, Reporter& r) {
  ++n_.events;
  // Only the plant's own participant can end the run (admission.hpp); a repeated stop changes nothing.
  if (e.kind() == tsmpc::msg::RunEventKind::EVENT_STOP && e.source() == "plant" && genuine && !stop_steps_) {
    stop_steps_ = e.step();
    drain_until_ = now + drain_timeout_;
    r.log(Level::info, "stop event: " + std::to_string(*stop_steps_) + " steps; draining");
  }
}

std::optional<Clock::duration> Completeness::wait_for(Clock::time_point now) const {
  if (!stop_steps_) return std::nullopt;
  return std::min<Clock::duration>(drain_until_ - now, std::chrono::milliseconds(50));
}

bool Completeness::complete() const {
  if (!stop_steps_) return false;
  const uint64_t k = *stop_steps_;
  return n_.states >= k && n_.memberships >= k && n_.commands >= k && n_.local_controls >= k * expect_workers_;
}

std::optional<RecordingVerdict> Completeness::check(bool writers_gone, const ForeignCounts& foreign,
                                                    uint64_t intrusions, Clock::time_point now, Reporter& r) {
  if (!stop_steps_) return std::nullopt;
  const uint64_t k = *stop_steps_;
  const bool done = complete();
  if (!(done || now >= drain_until_ || (writers_gone && drained_after_gone_))) {
    drained_after_gone_ = writers_gone;  // one more take after they left, then the verdict
    return std::nullopt;
  }
  RecordingVerdict v;
  v.complete = done;
  v.steps = *stop_steps_;
  v.reason = done ? "complete" : writers_gone ? "writers gone" : "drain timeout";
  v.json = nlohmann::json({{"steps", k},
                           {"states", n_.states},
                           {"memberships", n_.memberships},
                           {"local_controls", n_.local_controls},
                           {"commands", n_.commands},
                           {"expected_local_controls", k * expect_workers_},
                           {"foreign_samples",
                            {{"plant_state", foreign.plant_state},
                             {"membership", foreign.membership},
                             {"local_control", foreign.local_control},
                             {"command", foreign.command}}},
                           {"intrusions", intrusions},
                           {"reason", v.reason}})
               .dump();
  const auto of = [](uint64_t n, uint64_t expected) { return std::to_string(n) + "/" + std::to_string(expected); };
  if (done)
    r.log(Level::info, "drained: every sample of the " + std::to_string(k) + " steps recorded");
  else
    r.log(Level::warn, "recording incomplete (" +
                           std::string(writers_gone ? "every loop writer is gone" : "drain timeout") +
                           "): states " + of(n_.states, k) + ", memberships " + of(n_.memberships, k) + ", local " +
                           of(n_.local_controls, k * expect_workers_) + ", commands " + of(n_.commands, k));
  return v;
}

}  // namespace tsmpc::loop
