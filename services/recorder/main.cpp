// tsmpc-recorder: writes every topic of the run to SQLite (recording::RunWriter: push() only
// enqueues, a background thread commits), so the database never slows the DDS threads or the
// loop; it takes samples at most once per --batch-ms (they wait in the KEEP_ALL readers). Its
// decisions: loop::Completeness and loop/recorder.hpp; this file is the wiring. Each batch it took
// also goes out as one LoopBatch while an observer reads them (dds/loop_batch.hpp).
#include <cstdio>

#include "service_util.hpp"
#include "proc/exit_code.hpp"
#include <tsmpc/dds/loop_batch.hpp>

#include "loop/recorder.hpp"
#include "loop/run_model.hpp"

namespace tdds = tsmpc::dds;
namespace deploy = tsmpc::deploy;
namespace loop = tsmpc::loop;
namespace recording = tsmpc::recording;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-recorder: records every topic of a run into a SQLite run database"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string db_path = "tsmpc-runs.db", system_path;
  int expect_workers = -1, batch_ms = 10;  // -1: the deployment's (deploy/deployment.hpp)
  double drain_s = 5.0;
  app.add_option("--db", db_path, "Run database (SQLite, created if missing; runs are appended)")->capture_default_str();
  app.add_option("--system", system_path, "System configuration (YAML): its model's vertices are the deployment's regions")
      ->required()->check(CLI::ExistingFile);
  app.add_option("--expect-workers", expect_workers, derived_help("LocalControl writers to wait for at start-up"))
      ->check(CLI::Range(0, 64));
  app.add_option("--drain-timeout", drain_s, "Seconds to wait for the last samples after the stop event")
      ->check(CLI::Range(0.0, 600.0))->capture_default_str();
  app.add_option("--batch-ms", batch_ms, "Take samples at most once per this many ms (0 = on every sample)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    load_system(system_path, o);
    expect_workers = or_derived(expect_workers, deployment_of(o).loop_writers(tdds::topic::local_control));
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

    // Start-up: the loop writers matched and the plant's RunInfo received (loop::RecorderStartup).
    loop::Completeness acct(expect_workers, seconds(drain_s));
    loop::RecorderStartup start(acct, expect_workers);
    const auto take_events = [&](std::vector<loop::TakenEvent>& into) {
      for (;;) {
        loop::TakenEvent t;
        fdds::SampleInfo si;
        // Diagnostics first: the plant's stop waits until its diagnostics are acked.
        const bool diagnostic = diagnostics.take(t.e, si);
        if (!diagnostic && !events.take(t.e, si)) return;
        t.recv_ns = si.reception_timestamp.to_ns(), t.src_ns = si.source_timestamp.to_ns();
        t.genuine = part->announced_as((diagnostic ? diagnostics : events).last_writer(), t.e.source().to_string());
        into.push_back(std::move(t));
      }
    };
    const auto matches = [&] {
      return loop::LoopMatches{states.matched(), mems.matched(), locals.matched(), cmds.matched()};
    };
    const auto sm = fdds::StatusMask::subscription_matched();
    for (auto* c : {&infos.condition(), &configs.condition(), &events.condition(), &diagnostics.condition()})
      c->set_enabled_statuses(fdds::StatusMask::data_available());
    if (!ctx.wait_until(
            [&] {
              msg::RunInfo ri;
              while (infos.take(ri)) start.info(ri);
              msg::ControllerConfig cc;
              while (configs.take(cc)) start.config(cc);
              take_events(start.events());
              out.greet();  // and repeated (the `every` below)
              return start.done(matches());
            },
            {&infos.condition(), &configs.condition(), &events.condition(), &diagnostics.condition(),
             &out.matched_condition(), &states.condition(sm), &mems.condition(sm), &locals.condition(sm), &cmds.condition(sm)},
            seconds(o.startup_timeout_s), tdds::LoopBatchWriter::kGreetingRepeat)) {
      if (sig.requested()) return to_int(ExitCode::ok);
      ctx.log().error("{}", start.timeout_line(matches()));
      return to_int(ExitCode::startup_timeout);
    }
    const msg::RunInfo& info = *start.run_info();
    const auto model = loop::recorded_model(info.config_json().to_string(), "run " + info.run_id().to_string());
    ctx.set_run_id(info.run_id().to_string());
    acct.begin(info.run_id().to_string(), info.steps());
    out.batcher().begin(info.run_id().to_string());
    db.begin_run(loop::run_row(info));
    tdds::Waiter w;
    w.attach(sig.guard());
    for (auto* c : {&states.condition(), &mems.condition(), &locals.condition(), &cmds.condition(),
                    &configs.condition(), &events.condition(), &diagnostics.condition()}) {
      c->set_enabled_statuses(fdds::StatusMask::data_available());
      w.attach(*c);
    }
    // LocalControl: also wake on a lost writer, to report its release (the blender's resend waits for it).
    locals.condition().set_enabled_statuses(fdds::StatusMask::data_available() << fdds::StatusMask::liveliness_changed()
                                            << fdds::StatusMask::subscription_matched());
    w.attach(out.matched_condition());
    bool viewed = false;  // an observer reads the loop batches
    ctx.ready("recording run " + acct.run_id() + " to " + db_path);
    ctx.log().info("recording run {} ({} steps)", acct.run_id(), info.steps());
    tdds::Waiter pause;  // batching: only the shutdown guard
    pause.attach(sig.guard());
    loop::RunSummary summary(*model);          // end-of-run indexes (common/metrics)
    loop::RunRecord record(acct, summary, loop::message_sizes(*model));
    const auto record_config = [&](const msg::ControllerConfig& cc) {
      if (const auto r = record.config(cc, rep)) db.push(*r);
    };
    for (const auto& cc : start.configs()) record_config(cc);
    // Stores a loop topic's samples, refusing invalid ones and another run's. Per-step path: no (docs/architecture.md).
    const auto take_loop = [&]<class T>(tdds::Reader<T>& reader) {
      T s;
      for (fdds::SampleInfo si; reader.take(s, si);) {
        const auto when = loop::stored_times(si.reception_timestamp.to_ns(), si.source_timestamp.to_ns());
        auto r = record.sample(s, when, rep);
        if (!r) continue;
        if (viewed) out.batcher().add(s, tdds::sample_times(when.recv_ns, when.src_ns));
        db.push(std::move(*r));
      }
    };
    const auto store = [&](const loop::TakenEvent& t) {
      if (const auto r = record.event(t, Clock::now(), rep)) db.push(*r);
    };
    const auto await_viewed = [&](int readers) {  // the last batch's readers (loop::LastBatchAcks)
      loop::LastBatchAcks acks(readers, Clock::now() + seconds(1));
      for (std::vector<loop::TakenEvent> late; !acks.done(Clock::now()); late.clear()) {
        w.wait(acks.left(Clock::now()));
        take_events(late);
        for (const auto& t : late) acks.event(t), store(t);
      }
      if (const auto l = acks.shortfall()) ctx.log().warn("{}", *l);
    };
    std::vector<loop::TakenEvent> taken = std::move(start.events());  // handled before the first wait
    for (;;) {
      if (taken.empty()) {
        const auto now = Clock::now();
        // No event need come before a repeated greeting is due (LoopBatchWriter).
        const auto d = loop::recorder_wait(acct.wait_for(now), out.greeting_due(), now);
        if (d) w.wait(*d); else w.wait_forever();
      }
      if (sig.requested()) break;
      // Before the take: our history released the lost writer, so what it holds is the new owner's.
      if (const auto lost = locals.writer_lost()) {
        ctx.log().info("a local-control writer was lost ({}; {}): released", lost->writer, lost->detail());
        rep.event(loop::writer_lost_event(lost->writer, lost->detail(), acct.received_step()));
      }
      viewed = out.greet();
      take_loop(states), take_loop(mems), take_loop(locals), take_loop(cmds);
      if (viewed) {
        out.batcher().set_foreign({states.foreign(), mems.foreign(), locals.foreign(), cmds.foreign()});
        out.send();
      }
      for (msg::ControllerConfig cc; configs.take(cc);) record_config(cc);
      take_events(taken);
      for (const auto& t : taken) store(t);
      taken.clear();
      // Every loop writer gone (the services exit after the stop, once their samples are acked):
      // what is not in our histories now will never come.
      const loop::ForeignCounts foreign{states.foreign(), mems.foreign(), locals.foreign(), cmds.foreign()};
      if (const auto v = acct.check(matches().none(), foreign, ctx.intrusions(), Clock::now(), rep)) {
        db.push(loop::verdict_row(*v));
        if (viewed) out.send(/*last=*/true), await_viewed(out.matched());
        break;
      }
      if (batch_ms > 0 && !acct.draining()) pause.wait(std::chrono::milliseconds(batch_ms));
    }
    const bool ended = acct.draining();
    if (ended) db.end_run();  // marks complete with ended_at, waits for the commit
    const auto st = db.flush();
    ctx.log().info("{}", loop::recorded_line(ended, acct.run_id(), acct.counts(), st, db.last_error()));
    if (ended) for (const auto& line : summary.lines(info.ts())) ctx.log().info("{}", line);
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    return exit_on_error("tsmpc-recorder", e);
  }
}
