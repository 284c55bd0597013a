// tsmpc-recorder: subscribes to every topic and writes the run to SQLite through the recording
// library (recording::RunWriter: push() only enqueues, a background thread commits batches), so
// the DDS threads and the loop are never slowed down by the database. It takes samples in
// batches (at most one wake-up per --batch-ms, the samples wait in the KEEP_ALL reader
// histories meanwhile): waking for each of the ~7 samples of a step cost the loop CPU on 2 cores.
// What it holds of the run, the drain after the stop and the verdict: loop::Completeness.
// Each batch it took of its run's loop samples also goes out as one LoopBatch (tsmpc/loop_batch)
// while an observer reads them (dds/loop_batch.hpp): the bridge's one delivery per batch.
#include <cstdio>
#include <type_traits>
#include <nlohmann/json.hpp>

#include "service_util.hpp"
#include "proc/exit_code.hpp"
#include <tsmpc/dds/loop_batch.hpp>

#include "loop/completeness.hpp"
#include "loop/run_summary.hpp"
#include "recording/run_db.hpp"

namespace tdds = tsmpc::dds;
namespace deploy = tsmpc::deploy;
namespace loop = tsmpc::loop;
namespace recording = tsmpc::recording;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

recording::PlantStateRow row(const msg::PlantState& s) {
  return {.step = s.step(), .t = s.t(), .x = s.x(), .u_prev = s.u_prev(), .ydes = s.y_des(), .x_true = s.x_true(),
          .disturbance = s.disturbance()};
}
recording::MembershipRow row(const msg::Membership& m) {
  return {.step = m.step(), .theta1 = m.theta()[0], .theta2 = m.theta()[1], .mu = m.mu(), .outside = m.outside()};
}
recording::LocalControlRow row(const msg::LocalControl& l) {
  return {.step = l.step(), .region = l.region(), .controller_id = l.controller_id().to_string(), .u = l.u(),
          .du = l.du(), .status = l.qp_status(), .iterations = static_cast<int>(l.iterations()), .solve_us = l.solve_us()};
}
recording::CommandRow row(const msg::Command& c) {
  return {.step = c.step(), .u = c.u(), .regions_mask = c.regions_mask(), .degraded = c.degraded()};
}
// The receive time is the middleware's reception timestamp (this host's clock when the sample
// arrived, not when a batch took it); both are ns since the Unix epoch.
recording::SampleTimes times(const fdds::SampleInfo& i) {
  const std::int64_t recv = i.reception_timestamp.to_ns();
  return {.recv_ns = recv > 0 ? recv
                              : std::chrono::duration_cast<std::chrono::nanoseconds>(
                                    std::chrono::system_clock::now().time_since_epoch()).count(),
          .src_ns = i.source_timestamp.to_ns()};
}

}  // namespace

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-recorder: records every topic of a run into a SQLite run database"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string db_path = "tsmpc-runs.db";
  int expect_workers = deploy::loop_writers(tdds::topic::local_control), batch_ms = 10;  // deploy/deployment.hpp
  double drain_s = 5.0;
  app.add_option("--db", db_path, "Run database (SQLite, created if missing; runs are appended)")->capture_default_str();
  app.add_option("--expect-workers", expect_workers, "LocalControl writers to wait for at start-up")
      ->check(CLI::Range(0, 64))->capture_default_str();
  app.add_option("--drain-timeout", drain_s, "Seconds to wait for the last samples after the stop event")
      ->check(CLI::Range(0.0, 600.0))->capture_default_str();
  app.add_option("--batch-ms", batch_ms, "Take samples at most once per this many ms (0 = on every sample)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    tdds::ServiceContext ctx("recorder", o, sig);
    ContextReporter rep(ctx);
    const Mode mode = ctx.mode();
    auto part = ctx.participant();
    const auto rq = [](fdds::DataReaderQos q) { return tdds::qos::recorder_reader(std::move(q)); };
    // Realtime period is unknown until RunInfo; deadlines are the loop's business, not ours.
    const tdds::Period none{0};
    const auto& loop = ctx.realtime_loop();
    tdds::Reader<msg::PlantState> states(part, rq(tdds::qos::plant_state_reader(mode, none, loop)));
    tdds::Reader<msg::Membership> mems(part, rq(tdds::qos::membership_reader(mode, none, loop)));
    tdds::Reader<msg::LocalControl> locals(part, rq(tdds::qos::local_control_reader(mode, none, loop, ctx.failover())));
    tdds::Reader<msg::Command> cmds(part, rq(tdds::qos::command_reader(mode, none, loop)));
    tdds::Reader<msg::ControllerConfig> configs(part, tdds::qos::controller_config_reader());
    tdds::Reader<msg::RunEvent> events(part, rq(tdds::qos::run_event_reader()));
    tdds::Reader<msg::RunEvent> diagnostics(part, rq(tdds::qos::run_event_reader()), tdds::topic::run_diagnostic);
    tdds::Reader<msg::RunInfo> infos(part, tdds::qos::run_info_reader());

    tdds::LoopBatchWriter out(part);  // the loop batches for observers
    recording::RunWriter db(db_path);
    ctx.log().info("domain {}, mode {}, recording to {}", o.domain, tdds::to_string(mode), db_path);

    // Start-up: the loop writers matched and the plant's RunInfo received. The workers' configurations are
    // durable but come on their own schedule (a short run can end first): they are collected before READY.
    loop::Completeness acct(expect_workers, seconds(drain_s));
    std::optional<msg::RunInfo> info;
    std::vector<msg::ControllerConfig> early_configs;
    // Events are taken from start-up on: a plant that gives up before every writer matched ends
    // the run it announced with a stop at 0 steps, and that run is recorded, not waited for.
    struct TakenEvent {
      msg::RunEvent e;
      fdds::SampleInfo info;
      bool genuine;  // its writer's participant is the service it names (admission.hpp)
    };
    std::vector<TakenEvent> early_events;
    const auto take_events = [&](std::vector<TakenEvent>& into) {
      for (;;) {
        TakenEvent t;
        // Diagnostics first: the plant's stop waits until its diagnostics are acked.
        const bool diagnostic = diagnostics.take(t.e, t.info);
        if (!diagnostic && !events.take(t.e, t.info)) return;
        t.genuine = part->announced_as((diagnostic ? diagnostics : events).last_writer(), t.e.source().to_string());
        into.push_back(std::move(t));
      }
    };
    const auto announced_run_stopped = [&] {
      for (const auto& t : early_events)
        if (info && t.genuine && t.e.kind() == msg::RunEventKind::EVENT_STOP && t.e.source() == "plant" &&
            t.e.run_id() == info->run_id())
          return true;
      return false;
    };
    const auto sm = fdds::StatusMask::subscription_matched();
    infos.condition(fdds::StatusMask::data_available());
    configs.condition(fdds::StatusMask::data_available());
    events.condition(fdds::StatusMask::data_available());
    diagnostics.condition(fdds::StatusMask::data_available());
    if (!ctx.wait_until(
            [&] {
              msg::RunInfo ri;
              // A replay (tsmpc-replay) on the domain is no run to record: its database exists.
              while (infos.take(ri))
                if (ri.mode() != "replay") info = ri;
              msg::ControllerConfig cc;
              while (configs.take(cc)) { acct.config_seen(cc.region()); early_configs.push_back(cc); }
              take_events(early_events);
              out.greet();  // and repeated (the `every` below)
              return info && ((states.matched() >= 1 && mems.matched() >= 1 && locals.matched() >= expect_workers &&
                               cmds.matched() >= 1 && acct.config_regions() >= expect_workers) ||
                              announced_run_stopped());
            },
            {&infos.condition(), &configs.condition(), &events.condition(), &diagnostics.condition(),
             &out.matched_condition(), &states.condition(sm), &mems.condition(sm), &locals.condition(sm), &cmds.condition(sm)},
            seconds(o.startup_timeout_s), tdds::LoopBatchWriter::kGreetingRepeat)) {
      if (sig.requested()) return to_int(ExitCode::ok);
      ctx.log().error("start-up timeout: run info {}, plant {}, estimator {}, workers {}/{}, blender {}, configs {}/{}",
                      info ? "yes" : "no", states.matched(), mems.matched(), locals.matched(), expect_workers,
                      cmds.matched(), acct.config_regions(), expect_workers);
      return to_int(ExitCode::startup_timeout);
    }
    ctx.set_run_id(info->run_id().to_string());
    acct.begin(info->run_id().to_string());
    out.batcher().begin(info->run_id().to_string());
    db.begin_run({.run_id = info->run_id().to_string(), .started_at = info->started_at().to_string(),
                  .ended_at = std::nullopt, .mode = info->mode().to_string(), .scenario = info->scenario().to_string(),
                  .config_json = info->config_json().to_string(), .complete = false});
    tdds::Waiter w;
    w.attach(sig.guard());
    for (auto* c : {&states.condition(), &mems.condition(), &locals.condition(), &cmds.condition(),
                    &configs.condition(), &events.condition(), &diagnostics.condition()}) {
      c->set_enabled_statuses(fdds::StatusMask::data_available());
      w.attach(*c);
    }
    w.attach(out.matched_condition());
    bool viewed = false;  // an observer reads the loop batches
    ctx.ready("recording run " + acct.run_id() + " to " + db_path);
    ctx.log().info("recording run {} ({} steps)", acct.run_id(), info->steps());
    tdds::Waiter pause;  // batching: only the shutdown guard
    pause.attach(sig.guard());
    loop::RunSummary summary;  // end-of-run indexes (common/metrics)
    auto record_config = [&](const msg::ControllerConfig& cc) {
      // Another run's configuration (a replay's, or a deployment's on the same domain).
      if (cc.run_id().size() != 0 && cc.run_id().to_string() != acct.run_id()) return;
      if (!tdds::region_in_range(cc.region())) {
        ctx.refuse(tdds::topic::controller_config, 0, "region " + std::to_string(int(cc.region())) + " out of range 1..4");
        return;
      }
      db.push(recording::ControllerConfigRow{
          .region = cc.region(), .controller_id = cc.controller_id().to_string(), .method = tdds::to_string(cc.method()),
          .nc = cc.nc(), .np = cc.np(), .lambda_json = nlohmann::json(cc.lambda()).dump(), .strength = cc.strength(),
          .received_step = acct.received_step()});
    };
    for (const auto& cc : early_configs) record_config(cc);
    // Stores what arrived on a loop topic; invalid samples and another run's are refused, not stored.
    // Per-step path: no (the service thread takes in batches, off the loop; docs/architecture.md).
    auto take_loop = [&]<class T>(tdds::Reader<T>& reader, const char* topic, loop::LoopTopic t) {
      T s;
      for (fdds::SampleInfo si; reader.take(s, si);) {
        if (auto bad = tdds::invalid(s)) { rep.refuse(topic, s.step(), *bad); continue; }
        if (!acct.own_run(s.run_id().to_string(), topic, s.step(), rep)) continue;
        auto r = row(s);
        const auto when = times(si);
        r.times = when;
        if (viewed) out.batcher().add(s, tdds::sample_times(when.recv_ns, when.src_ns));
        db.push(r);
        acct.recorded(t, s.step());
        if constexpr (std::is_same_v<T, msg::PlantState>) summary.state(s.step(), s.x_true(), s.y_des());  // indexes on the true state
        if constexpr (std::is_same_v<T, msg::LocalControl>) summary.solve(s.solve_us());
      }
    };

    std::vector<TakenEvent> taken = std::move(early_events);  // handled before the first wait
    for (;;) {
      if (taken.empty()) {
        const auto now = Clock::now();
        auto d = acct.wait_for(now);
        // No event need come before a repeated greeting is due (LoopBatchWriter).
        if (const auto g = out.greeting_due()) d = std::min(d.value_or(Clock::duration::max()), std::max(*g - now, Clock::duration{}));
        if (d) w.wait(*d); else w.wait_forever();
      }
      if (sig.requested()) break;
      viewed = out.greet();
      take_loop(states, tdds::topic::plant_state, loop::LoopTopic::plant_state);
      take_loop(mems, tdds::topic::membership, loop::LoopTopic::membership);
      take_loop(locals, tdds::topic::local_control, loop::LoopTopic::local_control);
      take_loop(cmds, tdds::topic::command, loop::LoopTopic::command);
      if (viewed) {
        out.batcher().set_foreign({states.foreign(), mems.foreign(), locals.foreign(), cmds.foreign()});
        out.send();
      }
      msg::ControllerConfig cc;
      while (configs.take(cc)) record_config(cc);
      take_events(taken);
      for (const auto& [e, ei, genuine] : taken) {
        if (!acct.own_event(e.run_id().to_string())) continue;  // another run's event (same domain)
        // An event whose writer's participant is not the service it names is recorded as what
        // it is, and never acted on (admission.hpp).
        const bool change = e.kind() == msg::RunEventKind::EVENT_CONTROLLER_CHANGE;
        db.push(recording::EventRow{
            .step = e.step(), .kind = tdds::to_string(e.kind()),
            .source = genuine ? e.source().to_string() : "foreign:" + e.source().to_string(), .text = e.text().to_string(),
            .change = change ? std::optional(recording::ControllerChange{e.region(), e.from_controller().to_string(),
                                                                         e.to_controller().to_string(), e.strength()})
                             : std::nullopt,
            .times = times(ei)});
        acct.event(e, genuine, Clock::now(), rep);
      }
      taken.clear();
      // Every loop writer gone (the services exit after the stop, once their samples are acked):
      // what is not in our histories now will never come.
      const bool writers_gone =
          states.matched() == 0 && mems.matched() == 0 && locals.matched() == 0 && cmds.matched() == 0;
      const loop::ForeignCounts foreign{states.foreign(), mems.foreign(), locals.foreign(), cmds.foreign()};
      if (const auto v = acct.check(writers_gone, foreign, ctx.intrusions(), Clock::now(), rep)) {
        db.push(recording::EventRow{.step = v->steps, .kind = v->kind(), .source = "recorder", .text = v->json,
                                    .change = std::nullopt});
        if (viewed) out.send(/*last=*/true);
        break;
      }
      if (batch_ms > 0 && !acct.draining()) pause.wait(std::chrono::milliseconds(batch_ms));
    }
    const bool ended = acct.draining();
    if (ended) db.end_run();  // marks complete with ended_at, waits for the commit
    const auto st = db.flush();
    const auto& n = acct.counts();
    ctx.log().info("{} run {}: {} states, {} memberships, {} local controls, {} commands, {} events; "
                   "{} rows committed in {} batches, {} failed{}",
                   ended ? "recorded" : "interrupted", acct.run_id(), n.states, n.memberships, n.local_controls, n.commands,
                   n.events, st.rows_committed, st.batches, st.rows_failed,
                   st.rows_failed ? " (" + db.last_error() + ")" : std::string());
    if (ended) for (const auto& line : summary.lines(info->ts())) ctx.log().info("{}", line);
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-recorder: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
}
