#pragma once
// The recorder's completeness accounting: which samples of the announced run it holds per topic,
// the drain after the plant's stop, and the recording_complete / recording_incomplete verdict.
// Samples of another run are refused here; invalid ones are the caller's (tdds::invalid).
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "loop/reporter.hpp"

namespace tsmpc::loop {

// The loop topics whose samples are counted against the announced step count.
enum class LoopTopic { plant_state, membership, local_control, command };

struct RecordedCounts {
  uint64_t states = 0, memberships = 0, local_controls = 0, commands = 0, events = 0;
  // Distinct (step, region) pairs of the local controls, and rows for a pair already held (a
  // standby's answer taken before the owner's, or around a failover): a region answered a step
  // when its pair is held, however many rows it has.
  uint64_t local_pairs = 0, local_repeats = 0;
};

// What the loop writers said they wrote (their `written` events at their stop), per topic, and
// how many writers said so.
struct WrittenCounts {
  std::array<uint64_t, 4> samples{};  // by LoopTopic
  std::array<int, 4> writers{};
};

// Samples of writers the deployment does not expect, per topic (admission.hpp): never stored.
struct ForeignCounts {
  uint64_t plant_state = 0, membership = 0, local_control = 0, command = 0;
};

struct RecordingVerdict {
  bool complete = false;
  std::string reason;  // "complete", "writers gone" or "drain timeout"
  uint32_t steps = 0;
  std::string json;    // the event's text: the counts, foreign samples, intrusions, reason
  const char* kind() const { return complete ? "recording_complete" : "recording_incomplete"; }
};

// Per-step path (docs/architecture.md): no method. The recorder counts every sample, off the
// loop (it takes in batches on its own thread and queues heap-allocated rows for SQLite).
class Completeness {
 public:
  Completeness(int expect_workers, Clock::duration drain_timeout);

  // Start-up: the controller configurations seen, as distinct regions in 1..expect_workers (the model's V).
  void config_seen(int region);
  int config_regions() const { return config_regions_; }

  // The run announced by the plant's RunInfo, with its step count; every later sample is
  // checked against it.
  void begin(std::string run_id, uint32_t steps = 0) {
    run_ = std::move(run_id);
    answered_.assign(steps, 0);
  }
  const std::string& run_id() const { return run_; }
  // True for a sample of the recorded run; otherwise it is refused through `r`.
  bool own_run(const std::string& id, const char* topic, uint32_t step, Reporter& r) const;
  // Events without a run id (before the service had one) belong to every run.
  bool own_event(const std::string& id) const { return id.empty() || id == run_; }

  // A stored sample of the run; a local control with its region (1..64).
  void recorded(LoopTopic topic, uint32_t step);
  void recorded_local(uint32_t step, int region);
  // A stored event. The first genuine stop of the plant announces the step count and starts
  // the drain (until now + drain timeout). A genuine `written` event (ServiceContext::
  // report_written) tells what its writer wrote: once the plant, the estimator, the blender and
  // every worker told, the recording is complete when it holds what they wrote (under loss a
  // best-effort loop reader that lost a state never answered it: fewer than one per step).
  void event(const tsmpc::msg::RunEvent& e, bool genuine, Clock::time_point now, Reporter& r);

  // The newest plant state step so far (0 before any): a configuration's received_step.
  uint32_t received_step() const { return last_step_ < 0 ? 0 : static_cast<uint32_t>(last_step_); }
  std::optional<uint32_t> stop_steps() const { return stop_steps_; }
  bool draining() const { return stop_steps_.has_value(); }
  // How long to wait for samples: nullopt (until one arrives) before the stop; while draining,
  // until the drain deadline but at most 50 ms, so writers leaving are noticed.
  std::optional<Clock::duration> wait_for(Clock::time_point now) const;

  // After each take while draining: the verdict once every sample of the announced steps is
  // held, the drain deadline has passed, or every loop writer is gone and one more take after
  // that found nothing to complete it (what is not in the reader histories then never comes).
  // nullopt: keep draining (or not stopped yet). Logs the outcome.
  std::optional<RecordingVerdict> check(bool writers_gone, const ForeignCounts& foreign, uint64_t intrusions,
                                        Clock::time_point now, Reporter& r);

  bool complete() const;
  const RecordedCounts& counts() const { return n_; }
  const WrittenCounts& written() const { return written_; }
  // What complete() asks for of `topic`: what its writers wrote once they all told, else one
  // sample per step (per step and worker for the local controls, as distinct pairs).
  uint64_t expected(LoopTopic topic) const;

 private:
  uint64_t expect_workers_;
  Clock::duration drain_timeout_;
  std::string run_;
  std::array<bool, 256> config_region_{};
  int config_regions_ = 0;
  RecordedCounts n_;
  WrittenCounts written_;
  int64_t last_step_ = -1;
  std::vector<uint64_t> answered_;  // per step: the regions (bit region - 1) whose local control is held
  std::optional<uint32_t> stop_steps_;
  Clock::time_point drain_until_{};
  bool drained_after_gone_ = false;
};

}  // namespace tsmpc::loop
