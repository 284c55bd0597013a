#pragma once
// The recorder's decisions beside Completeness: what its start-up waits for (the run's RunInfo,
// every loop writer and worker configuration, or that run's stop), the rows it stores of what it
// took (invalid samples and another run's refused, foreign events stored as what they are), how
// long its loop waits, and its last log line. No DDS entity: the recorder's main takes the samples
// and pushes the rows (unit-tested in tests/loop with a fake clock).
// Per-step path (docs/architecture.md): no method; the recorder's, off the loop.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <tsmpc/dds/validate.hpp>

#include "loop/completeness.hpp"
#include "loop/reporter.hpp"
#include "loop/run_summary.hpp"
#include "recording/run_db.hpp"

namespace tsmpc::loop {

// Writers matched on the loop topics.
struct LoopMatches {
  int states = 0, memberships = 0, local_controls = 0, commands = 0;
  // Every loop writer gone (the services exit after the stop, once their samples are acked).
  bool none() const { return states == 0 && memberships == 0 && local_controls == 0 && commands == 0; }
};

// A run event as taken, before it is stored or acted on.
struct TakenEvent {
  tsmpc::msg::RunEvent e;
  std::int64_t recv_ns = 0, src_ns = 0;  // the middleware's reception and source timestamps
  bool genuine = false;  // its writer's participant is the service it names (admission.hpp)
};

// What the recorder collects until it is READY.
class RecorderStartup {
 public:
  RecorderStartup(Completeness& acct, int expect_workers);
  // The plant's RunInfo. A replay's (tsmpc-replay on the domain) is no run to record: its database exists.
  void info(const tsmpc::msg::RunInfo& ri);
  // The workers' configurations are durable but come on their own schedule (a short run can end
  // first): they are collected before READY, and stored once the run is open.
  void config(const tsmpc::msg::ControllerConfig& cc);
  const std::vector<tsmpc::msg::ControllerConfig>& configs() const { return configs_; }
  // Events are taken from start-up on: a plant that gives up before every writer matched ends the
  // run it announced with a stop at 0 steps, and that run is recorded, not waited for.
  std::vector<TakenEvent>& events() { return events_; }
  // Over: the run's RunInfo, and every loop writer matched and every worker's configuration, or
  // that run's genuine stop.
  bool done(const LoopMatches& m) const;
  // The error logged when the start-up timed out.
  std::string timeout_line(const LoopMatches& m) const;
  const std::optional<tsmpc::msg::RunInfo>& run_info() const { return info_; }

 private:
  bool announced_run_stopped() const;
  Completeness& acct_;
  int expect_workers_;
  std::optional<tsmpc::msg::RunInfo> info_;
  std::vector<tsmpc::msg::ControllerConfig> configs_;
  std::vector<TakenEvent> events_;
};

// A sample's times as stored: the middleware's reception timestamp (this host's clock when the
// sample arrived, not when a batch took it), the wall clock when it gave none, and the source
// timestamp; ns since the Unix epoch.
recording::SampleTimes stored_times(std::int64_t recv_ns, std::int64_t src_ns);

// The runs row of the announced run (complete once end_run marks it).
recording::RunInfo run_row(const tsmpc::msg::RunInfo& ri);


// What the recorder stores of what it took during the run, counted in `acct` and summarised in
// `summary` (the end-of-run indexes).
class RunRecord {
 public:
  // Samples of the model of `sizes` (the run's: loop::recorded_model); others are refused.
  RunRecord(Completeness& acct, RunSummary& summary, const dds::MessageSizes& sizes)
      : acct_(acct), summary_(summary), sizes_(sizes) {}
  // A loop sample and its stored times: its row; nullopt (refused through r) when it is invalid
  // or another run's.
  std::optional<recording::PlantStateRow> sample(const tsmpc::msg::PlantState& s, recording::SampleTimes t, Reporter& r);
  std::optional<recording::MembershipRow> sample(const tsmpc::msg::Membership& m, recording::SampleTimes t, Reporter& r);
  std::optional<recording::LocalControlRow> sample(const tsmpc::msg::LocalControl& l, recording::SampleTimes t,
                                                   Reporter& r);
  std::optional<recording::CommandRow> sample(const tsmpc::msg::Command& c, recording::SampleTimes t, Reporter& r);
  // A worker's configuration: nullopt for another run's (a replay's, or a deployment's on the same
  // domain) and for a region out of range (refused).
  std::optional<recording::ControllerConfigRow> config(const tsmpc::msg::ControllerConfig& cc, Reporter& r) const;
  // An event of the run (or of none yet): its row, a foreign one's source "foreign:<source>", and
  // counted (Completeness::event, which acts only on genuine ones); nullopt for another run's.
  std::optional<recording::EventRow> event(const TakenEvent& t, Clock::time_point now, Reporter& r);

 private:
  template <class T>
  bool admit(const T& s, const char* topic, Reporter& r);
  Completeness& acct_;
  RunSummary& summary_;
  dds::MessageSizes sizes_;
};

// The verdict as the recorder's own event.
recording::EventRow verdict_row(const RecordingVerdict& v);

// How long the recorder's loop waits for samples: what the drain asks (Completeness::wait_for),
// but no later than a repeated greeting of the loop batches' readers is due; nullopt: until one comes.
std::optional<Clock::duration> recorder_wait(std::optional<Clock::duration> drain,
                                             std::optional<Clock::time_point> greeting_due, Clock::time_point now);

// After the recorder's last loop batch, the observers that said they took it. A best-effort
// reader cannot acknowledge it, and the batch writer's deletion is announced by discovery, which
// can overtake the batch at the reader (Fast DDS then drops it); so the recorder keeps the writer
// until each matched reader's observer said so (a genuine viewed event), or until `until`.
class LastBatchAcks {
 public:
  LastBatchAcks(int readers, Clock::time_point until) : readers_(readers), until_(until) {}
  void event(const TakenEvent& t) { seen_ += t.genuine && t.e.kind() == tsmpc::msg::RunEventKind::EVENT_VIEWED; }
  bool done(Clock::time_point now) const { return seen_ >= readers_ || now >= until_; }
  Clock::duration left(Clock::time_point now) const { return now < until_ ? until_ - now : Clock::duration{0}; }
  // The warning when some did not say so in time; nullopt when all did.
  std::optional<std::string> shortfall() const;

 private:
  int readers_, seen_ = 0;
  Clock::time_point until_;
};

// The recorder's last line: what it recorded of the run and what the database committed.
// The event that says the recorder's LocalControl reader released `writer` (its GUID) at the
// newest state `step`: the blender's lockstep resend waits for it (BlendScheduler).
tsmpc::msg::RunEvent writer_lost_event(const std::string& writer, const std::string& detail, uint32_t step);

std::string recorded_line(bool ended, const std::string& run_id, const RecordedCounts& n,
                          const recording::WriterStats& st, const std::string& last_error);

}  // namespace tsmpc::loop
