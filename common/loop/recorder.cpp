#include "loop/recorder.hpp"

#include <algorithm>
#include <type_traits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <tsmpc/dds/validate.hpp>

#include "deploy/topics.hpp"

namespace tsmpc::loop {

namespace msg = tsmpc::msg;


RecorderStartup::RecorderStartup(Completeness& acct, int expect_workers)
    : acct_(acct), expect_workers_(expect_workers) {}

void RecorderStartup::info(const msg::RunInfo& ri) {
  if (ri.mode() != "replay") info_ = ri;
}

void RecorderStartup::config(const msg::ControllerConfig& cc) {
  acct_.config_seen(cc.region());
  configs_.push_back(cc);
}

bool RecorderStartup::announced_run_stopped() const {
  for (const auto& t : events_)
    if (info_ && t.genuine && t.e.kind() == msg::RunEventKind::EVENT_STOP && t.e.source() == "plant" &&
        t.e.run_id() == info_->run_id())
      return true;
  return false;
}

bool RecorderStartup::done(const LoopMatches& m) const {
  return info_ && ((m.states >= 1 && m.memberships >= 1 && m.local_controls >= expect_workers_ && m.commands >= 1 &&
                    acct_.config_regions() >= expect_workers_) ||
                   announced_run_stopped());
}

std::string RecorderStartup::timeout_line(const LoopMatches& m) const {
  return fmt::format("start-up timeout: run info {}, plant {}, estimator {}, workers {}/{}, blender {}, configs {}/{}",
                     info_ ? "yes" : "no", m.states, m.memberships, m.local_controls, expect_workers_, m.commands,
                     acct_.config_regions(), expect_workers_);
}

recording::SampleTimes stored_times(std::int64_t recv_ns, std::int64_t src_ns) {
  return {.recv_ns = recv_ns > 0 ? recv_ns
                                 : std::chrono::duration_cast<std::chrono::nanoseconds>(
                                       std::chrono::system_clock::now().time_since_epoch())
                                       .count(),
          .src_ns = src_ns};
}

recording::RunInfo run_row(const msg::RunInfo& ri) {
  return {.run_id = ri.run_id().to_string(), .started_at = ri.started_at().to_string(), .ended_at = std::nullopt,
          .mode = ri.mode().to_string(), .scenario = ri.scenario().to_string(),
          .config_json = ri.config_json().to_string(), .complete = false};
}

template <class T>
bool RunRecord::admit(const T& s, const char* topic, Reporter& r) {
  if (auto bad = dds::invalid(s, sizes_)) {
    r.refuse(topic, s.step(), *bad);
    return false;
  }
  return acct_.own_run(s.run_id().to_string(), topic, s.step(), r);
}

std::optional<recording::PlantStateRow> RunRecord::sample(const msg::PlantState& s, recording::SampleTimes t,
                                                          Reporter& r) {
  if (!admit(s, deploy::topic::plant_state, r)) return std::nullopt;
  acct_.recorded(LoopTopic::plant_state, s.step());
  summary_.state(s.step(), s.x_true(), s.y_des());  // the indexes on the true state
  return recording::PlantStateRow{.step = s.step(),
                                  .t = s.t(),
                                  .x = {s.x().begin(), s.x().end()},
                                  .u_prev = {s.u_prev().begin(), s.u_prev().end()},
                                  .ydes = {s.y_des().begin(), s.y_des().end()},
                                  .x_true = {s.x_true().begin(), s.x_true().end()},
                                  .disturbance = {s.disturbance().begin(), s.disturbance().end()},
                                  .times = t};
}

std::optional<recording::MembershipRow> RunRecord::sample(const msg::Membership& m, recording::SampleTimes t,
                                                          Reporter& r) {
  if (!admit(m, deploy::topic::membership, r)) return std::nullopt;
  acct_.recorded(LoopTopic::membership, m.step());
  return recording::MembershipRow{.step = m.step(),
                                  .theta = {m.theta().begin(), m.theta().end()},
                                  .mu = {m.mu().begin(), m.mu().end()},
                                  .outside = m.outside(),
                                  .times = t};
}

std::optional<recording::LocalControlRow> RunRecord::sample(const msg::LocalControl& l, recording::SampleTimes t,
                                                            Reporter& r) {
  if (!admit(l, deploy::topic::local_control, r)) return std::nullopt;
  acct_.recorded_local(l.step(), l.region());
  summary_.solve(l.solve_us());
  return recording::LocalControlRow{.step = l.step(), .region = l.region(),
                                    .controller_id = l.controller_id().to_string(), .u = {l.u().begin(), l.u().end()},
                                    .du = {l.du().begin(), l.du().end()},
                                    .status = l.qp_status(), .iterations = static_cast<int>(l.iterations()),
                                    .solve_us = l.solve_us(), .times = t};
}

std::optional<recording::CommandRow> RunRecord::sample(const msg::Command& c, recording::SampleTimes t, Reporter& r) {
  if (!admit(c, deploy::topic::command, r)) return std::nullopt;
  acct_.recorded(LoopTopic::command, c.step());
  return recording::CommandRow{.step = c.step(), .u = {c.u().begin(), c.u().end()},
                               .regions_mask = static_cast<std::int64_t>(c.regions_mask()),
                               .degraded = c.degraded(), .times = t};
}

std::optional<recording::ControllerConfigRow> RunRecord::config(const msg::ControllerConfig& cc, Reporter& r) const {
  if (cc.run_id().size() != 0 && cc.run_id().to_string() != acct_.run_id()) return std::nullopt;
  if (!dds::region_in_range(cc.region(), sizes_)) {
    r.refuse(deploy::topic::controller_config, 0,
             "region " + std::to_string(int(cc.region())) + " out of range 1.." + std::to_string(sizes_.vertices));
    return std::nullopt;
  }
  return recording::ControllerConfigRow{
      .region = cc.region(), .controller_id = cc.controller_id().to_string(), .method = dds::to_string(cc.method()),
      .nc = cc.nc(), .np = cc.np(), .lambda_json = nlohmann::json(cc.lambda()).dump(), .strength = cc.strength(),
      .received_step = acct_.received_step()};
}

std::optional<recording::EventRow> RunRecord::event(const TakenEvent& t, Clock::time_point now, Reporter& r) {
  const auto& e = t.e;
  if (!acct_.own_event(e.run_id().to_string())) return std::nullopt;  // another run's event (same domain)
  // An event whose writer's participant is not the service it names is recorded as what it is,
  // and never acted on (admission.hpp).
  const bool change = e.kind() == msg::RunEventKind::EVENT_CONTROLLER_CHANGE;
  recording::EventRow row{
      .step = e.step(), .kind = dds::to_string(e.kind()),
      .source = t.genuine ? e.source().to_string() : "foreign:" + e.source().to_string(), .text = e.text().to_string(),
      .change = change ? std::optional(recording::ControllerChange{e.region(), e.from_controller().to_string(),
                                                                   e.to_controller().to_string(), e.strength()})
                       : std::nullopt,
      .times = stored_times(t.recv_ns, t.src_ns)};
  acct_.event(e, t.genuine, now, r);
  return row;
}

recording::EventRow verdict_row(const RecordingVerdict& v) {
  return {.step = v.steps, .kind = v.kind(), .source = "recorder", .text = v.json, .change = std::nullopt,
          .times = std::nullopt};
}

std::optional<Clock::duration> recorder_wait(std::optional<Clock::duration> drain,
                                             std::optional<Clock::time_point> greeting_due, Clock::time_point now) {
  if (!greeting_due) return drain;
  return std::min(drain.value_or(Clock::duration::max()), std::max(*greeting_due - now, Clock::duration{}));
}

msg::RunEvent writer_lost_event(const std::string& writer, const std::string& detail, uint32_t step) {
  msg::RunEvent e;
  e.kind(msg::RunEventKind::EVENT_WRITER_LOST);
  e.step(step);
  e.text("local_control writer " + writer + " lost (" + detail + "), released");
  e.writer(writer);
  return e;
}

std::string recorded_line(bool ended, const std::string& run_id, const RecordedCounts& n,
                          const recording::WriterStats& st, const std::string& last_error) {
  const std::string repeats =
      n.local_repeats ? fmt::format(" ({} of a (step, region) already held)", n.local_repeats) : std::string();
  return fmt::format("{} run {}: {} states, {} memberships, {} local controls{}, {} commands, {} events; "
                     "{} rows committed in {} batches, {} failed{}",
                     ended ? "recorded" : "interrupted", run_id, n.states, n.memberships, n.local_controls,
                     repeats, n.commands, n.events, st.rows_committed, st.batches, st.rows_failed,
                     st.rows_failed ? " (" + last_error + ")" : std::string());
}

std::optional<std::string> LastBatchAcks::shortfall() const {
  if (seen_ >= readers_) return std::nullopt;
  return std::to_string(seen_) + " of " + std::to_string(readers_) +
         " loop batch readers said that they took the last batch before the writer had to go";
}

}  // namespace tsmpc::loop
