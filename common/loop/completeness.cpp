#include "loop/completeness.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "deploy/deployment.hpp"

namespace tsmpc::loop {

Completeness::Completeness(int expect_workers, Clock::duration drain_timeout)
    : expect_workers_(static_cast<uint64_t>(std::max(expect_workers, 0))), drain_timeout_(drain_timeout) {}

void Completeness::config_seen(int region) {
  if (region < 0 || region >= static_cast<int>(config_region_.size())) return;
  const auto i = static_cast<std::size_t>(region);
  if (region >= 1 && region <= static_cast<int>(expect_workers_) && !config_region_[i]) ++config_regions_;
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

void Completeness::recorded_local(uint32_t step, int region) {
  recorded(LoopTopic::local_control, step);
  if (region < 1 || region > 64) return;  // refused before (dds::invalid): never counted as an answer
  // The announced steps were reserved at begin(); a later step (a plant that ran longer than it
  // announced) grows the table.
  if (answered_.size() <= step) answered_.resize(std::max<std::size_t>(step + 1, 2 * answered_.size()));
  const uint64_t bit = uint64_t{1} << (region - 1);
  if (answered_[step] & bit) {
    ++n_.local_repeats;
    return;
  }
  answered_[step] |= bit;
  ++n_.local_pairs;
}

namespace {
std::optional<LoopTopic> loop_topic(const std::string& name) {
  if (name == "tsmpc/plant_state") return LoopTopic::plant_state;
  if (name == "tsmpc/membership") return LoopTopic::membership;
  if (name == "tsmpc/local_control") return LoopTopic::local_control;
  if (name == "tsmpc/command") return LoopTopic::command;
  return std::nullopt;
}
}  // namespace

void Completeness::event(const tsmpc::msg::RunEvent& e, bool genuine, Clock::time_point now, Reporter& r) {
  ++n_.events;
  if (e.kind() == tsmpc::msg::RunEventKind::EVENT_WRITTEN && genuine) {
    const auto j = nlohmann::json::parse(e.text().to_string(), nullptr, /*allow_exceptions=*/false);
    const auto t = j.is_object() && j.contains("topic") && j["topic"].is_string() ? loop_topic(j["topic"]) : std::nullopt;
    if (!t || !j.contains("written") || !j["written"].is_number_unsigned()) {
      r.log(Level::warn, "a written event of " + e.source().to_string() + " is malformed, not counted: " + e.text().to_string());
      return;
    }
    const auto i = static_cast<std::size_t>(*t);
    written_.samples[i] += j["written"].get<uint64_t>();
    ++written_.writers[i];
    return;
  }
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

uint64_t Completeness::expected(LoopTopic topic) const {
  const uint64_t k = stop_steps_.value_or(0);
  const auto i = static_cast<std::size_t>(topic);
  const bool workers = topic == LoopTopic::local_control;
  const uint64_t writers = workers ? expect_workers_ : 1;
  if (static_cast<uint64_t>(written_.writers[i]) >= writers) return written_.samples[i];
  return workers ? k * expect_workers_ : k;
}

bool Completeness::complete() const {
  if (!stop_steps_) return false;
  // Local controls: every region of every step, or (once every writer told) every row written.
  const uint64_t k = *stop_steps_;
  const bool locals = n_.local_pairs >= k * expect_workers_ ||
                      (expected(LoopTopic::local_control) < k * expect_workers_ &&
                       n_.local_controls >= expected(LoopTopic::local_control));
  return n_.states >= expected(LoopTopic::plant_state) && n_.memberships >= expected(LoopTopic::membership) &&
         n_.commands >= expected(LoopTopic::command) && locals;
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
  // What the writers said they wrote (null for a topic whose writers did not all tell).
  const auto told = [&](LoopTopic t) {
    const auto i = static_cast<std::size_t>(t);
    const uint64_t writers = t == LoopTopic::local_control ? expect_workers_ : 1;
    return static_cast<uint64_t>(written_.writers[i]) >= writers ? nlohmann::json(written_.samples[i]) : nlohmann::json();
  };
  RecordingVerdict v;
  v.complete = done;
  v.steps = *stop_steps_;
  v.reason = done ? "complete" : writers_gone ? "writers gone" : "drain timeout";
  v.json = nlohmann::json({{"steps", k},
                           {"states", n_.states},
                           {"memberships", n_.memberships},
                           {"local_controls", n_.local_controls},
                           {"local_control_pairs", n_.local_pairs},
                           {"local_control_repeats", n_.local_repeats},
                           {"commands", n_.commands},
                           {"expected_local_controls", k * expect_workers_},
                           {"written",
                            {{"states", told(LoopTopic::plant_state)},
                             {"memberships", told(LoopTopic::membership)},
                             {"local_controls", told(LoopTopic::local_control)},
                             {"commands", told(LoopTopic::command)}}},
                           {"foreign_samples",
                            {{"plant_state", foreign.plant_state},
                             {"membership", foreign.membership},
                             {"local_control", foreign.local_control},
                             {"command", foreign.command}}},
                           {"intrusions", intrusions},
                           {"reason", v.reason}})
               .dump();
  const auto of = [](uint64_t n, uint64_t expected) { return std::to_string(n) + "/" + std::to_string(expected); };
  const bool per_step = n_.states >= k && n_.memberships >= k && n_.commands >= k && n_.local_pairs >= k * expect_workers_;
  if (done && per_step)
    r.log(Level::info, "drained: every sample of the " + std::to_string(k) + " steps recorded");
  else if (done)
    r.log(Level::info, "drained: every sample written recorded (states " + of(n_.states, k) + ", memberships " +
                           of(n_.memberships, k) + ", local " + of(n_.local_pairs, k * expect_workers_) +
                           ", commands " + of(n_.commands, k) +
                           " of one per step: the rest were never written, their states lost on the way)");
  else
    r.log(Level::warn, "recording incomplete (" +
                           std::string(writers_gone ? "every loop writer is gone" : "drain timeout") +
                           "): states " + of(n_.states, k) + ", memberships " + of(n_.memberships, k) + ", local " +
                           of(n_.local_pairs, k * expect_workers_) + ", commands " + of(n_.commands, k));
  return v;
}

}  // namespace tsmpc::loop
