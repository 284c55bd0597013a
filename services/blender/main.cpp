// tsmpc-blender: for step k, the memberships mu(k) and the four local controls u_j(k) -> the
// command u(k); it reads no plant state (u(k-1) comes from the local controls). The decisions
// (step window, deadlines, degraded or held commands, which controller is used, resends after a
// lost owner) are loop::BlendScheduler's
// (common/loop/blend_scheduler.hpp); this file wires it to the readers and writers, answers
// ADMIN_STATUS with the controllers in use, and asks for the scheduler's RESENDs.
#include <unistd.h>

#include <cstdio>
#include <mutex>
#include <optional>

#include "service_util.hpp"
#include "proc/exit_code.hpp"

#include "loop/blend_scheduler.hpp"

namespace tdds = tsmpc::dds;
namespace deploy = tsmpc::deploy;
namespace control = tsmpc::control;
namespace loop = tsmpc::loop;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-blender: blends the local controls with the memberships into the command u(k)"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path;
  double deadline_fraction = 0.6;
  // The deployment (deploy/deployment.hpp): every loop reader of the commands, every local-control writer.
  int expect_readers = -1, expect_workers = -1;  // -1: the deployment's, once the model is read
  app.add_option("--system", system_path, "System configuration (YAML)")->required()->check(CLI::ExistingFile);
  app.add_option("--deadline", deadline_fraction,
                 "Realtime: blend at this fraction of the period after step k's first sample arrived")
      ->check(CLI::Range(0.05, 0.95))
      ->capture_default_str();
  app.add_option("--expect-readers", expect_readers, derived_help("Command readers to wait for (plant, recorder)"))
      ->check(CLI::Range(0, 64));
  app.add_option("--expect-workers", expect_workers, derived_help("LocalControl writers to wait for at start-up"))
      ->check(CLI::Range(0, 64));
  tdds::parse_or_exit(app, argc, argv);

  try {
    const control::SystemConfig cfg = load_system(system_path, o);
    const deploy::Deployment dep = deployment_of(o);
    expect_readers = or_derived(expect_readers, dep.loop_readers(tdds::topic::command));
    expect_workers = or_derived(expect_workers, dep.loop_writers(tdds::topic::local_control));
    tdds::ServiceContext ctx("blender", o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(cfg.scenario.Ts));
    const bool realtime = ctx.mode() == Mode::realtime;
    const auto budget = std::chrono::duration_cast<Clock::duration>(ctx.period() * deadline_fraction);
    auto part = ctx.participant();
    tdds::Reader<msg::Membership> mems(part, tdds::qos::membership_reader(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    tdds::Reader<msg::LocalControl> locals(
        part, tdds::qos::local_control_reader(ctx.mode(), ctx.period(), ctx.realtime_loop(), ctx.failover()));
    tdds::Writer<msg::Command> out(part, tdds::qos::command_writer(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    EventWatcher events(part);
    tdds::Reader<msg::AdminRequest> admin_in(part, tdds::qos::run_event_reader());
    tdds::Reader<msg::AdminReply> replies_in(part, tdds::qos::run_event_reader());
    tdds::Writer<msg::AdminReply> admin_out(part, tdds::qos::run_event_writer());
    tdds::Writer<msg::AdminRequest> requests_out(part, tdds::qos::run_event_writer());

    ctx.log().info("domain {}, mode {}{}", o.domain, tdds::to_string(ctx.mode()),
                   realtime ? fmt::format(", period {} ms, deadline {} ms", ctx.period().count() / 1e6,
                                          std::chrono::duration<double, std::milli>(budget).count())
                            : std::string());
    const auto sm = fdds::StatusMask::subscription_matched();
    if (!ctx.wait_until(
            [&] {
              return mems.matched() >= dep.loop_writers(tdds::topic::membership) && locals.matched() >= expect_workers &&
                     out.matched_in_deployment() >= expect_readers;
            },
            {&mems.condition(sm), &locals.condition(sm), &out.condition(matched_mask())},
            seconds(o.startup_timeout_s))) {
      if (sig.requested()) return to_int(ExitCode::ok);
      ctx.log().error("start-up timeout: estimator {}, workers {}/{}, command readers {}/{}", mems.matched(),
                      locals.matched(), expect_workers, out.matched_in_deployment(), expect_readers);
      return to_int(ExitCode::startup_timeout);
    }
    // LocalControl: also wake when a writer is lost (liveliness or match), to ask for a resend.
    locals.condition().set_enabled_statuses(fdds::StatusMask::data_available() << fdds::StatusMask::liveliness_changed()
                                            << fdds::StatusMask::subscription_matched());

    ContextReporter reporter(ctx);
    loop::BlendSettings bs;
    bs.realtime = realtime;
    bs.budget = budget;
    bs.regions = cfg.model->nv();
    bs.u0 = cfg.scenario.u_prev0;
    const tdds::MessageSizes sizes = loop::message_sizes(*cfg.model);
    bs.request_prefix = "blender-" + std::to_string(::getpid());
    loop::BlendScheduler scheduler(bs, reporter, [&](const msg::Command& c) {
      ctx.checked_write(out.write(c), "command", c.step());
    });

    // Every loop sample is handled on the receive thread (tdds::DataCallback: one wake-up per
    // delivery) and a complete step blended there at once; this thread handles the control plane
    // (lost writers and resends, admin requests, events) and, in realtime, the deadlines. Both run
    // under `lock`. A handler that moved the next deadline earlier than this thread's wake-up
    // wakes it (`rewake`): in realtime, once per step (the first sample opens its deadline).
    std::mutex lock;
    std::optional<Clock::time_point> waking_at;  // under `lock`: this thread's next wake-up (nullopt: none)
    fdds::GuardCondition rewake;
    auto blend = [&] {
      scheduler.blend_ready(Clock::now());
      if (const auto next = scheduler.next_wake(); next && (!waking_at || *next < *waking_at))
        rewake.set_trigger_value(true);
    };
    // Taken into buffers of the largest model's capacity: the hot path allocates nothing.
    msg::Membership m = sample_buffer<msg::Membership>();
    msg::LocalControl l = sample_buffer<msg::LocalControl>();
    auto take_mems = [&] {
      while (mems.take(m)) {
        if (auto bad = tdds::invalid(m, sizes)) { ctx.refuse(tdds::topic::membership, m.step(), *bad); continue; }
        mems.bind_to_last_writer();  // the estimator of the first valid membership is the run's
        if (!ctx.has_run_id()) ctx.set_run_id(m.run_id().to_string());
        scheduler.on_membership(m, Clock::now());
      }
    };
    auto take_locals = [&] {
      while (locals.take(l)) {
        if (auto bad = tdds::invalid(l, sizes)) { ctx.refuse(tdds::topic::local_control, l.step(), *bad); continue; }
        if (!ctx.has_run_id()) ctx.set_run_id(l.run_id().to_string());
        scheduler.on_local(l, Clock::now());
      }
    };
    // Before READY: no loop sample is written before every service is ready. The two reader
    // callbacks: per-step path: yes (docs/architecture.md; their decisions are BlendScheduler's).
    std::vector<tdds::DataCallbackGuard> hot;
    hot.push_back(mems.on_data(lock, [&] { take_mems(); blend(); }));
    hot.push_back(locals.on_data(lock, [&] { take_locals(); blend(); }));
    ctx.ready("workers " + std::to_string(locals.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(rewake);
    w.attach(locals.condition());  // lost writers (the data goes to the handlers)
    w.attach(events.condition());
    w.attach(admin_in.condition());
    w.attach(replies_in.condition());
    for (auto& h : hot) w.attach(h.failed());
    while (!sig.requested()) {
      std::optional<Clock::time_point> next;
      {
        std::lock_guard g(lock);
        next = scheduler.next_wake();
        waking_at = next;
      }
      if (next)
        w.wait(*next - Clock::now());
      else
        w.wait_forever();
      rewake.set_trigger_value(false);  // before `next` is computed again: no handler's change is lost
      for (auto& h : hot) h.rethrow_if_failed();

      // A LocalControl writer lost (a killed owner, a worker that exited): lockstep re-asks once
      // the recorder released it too. Read before taking `lock`: the reader's status takes the
      // reader's own mutex.
      const auto lost = locals.writer_lost();
      const bool stopped = events.poll();
      std::lock_guard g(lock);
      if (lost) {
        ctx.log().info("a local-control writer was lost ({}; {})", lost->writer, lost->detail());
        scheduler.on_writer_lost(lost->writer, Clock::now());
      }
      scheduler.on_released(events.ready("recorder"), events.released("recorder"));
      if (realtime) scheduler.blend_ready(Clock::now());  // the deadlines that passed
      for (const auto& rq : scheduler.due_resends(Clock::now()))
        ctx.checked_write(requests_out.write(rq), "admin resend request", rq.step());
      msg::AdminReply rp;
      while (replies_in.take(rp))
        if (rp.kind() == msg::AdminKind::ADMIN_GRANT || rp.kind() == msg::AdminKind::ADMIN_RETIRED)
          scheduler.on_retiring(rp.controller_id().to_string());
      msg::AdminRequest rq;
      while (admin_in.take(rq))
        for (const auto& r : scheduler.owners(rq))
          ctx.checked_write(admin_out.write(r), "admin owner reply", r.last_step());
      if (stopped && o.exit_on_stop) break;
    }
    hot.clear();  // from here on this thread alone
    const auto& n = scheduler.counters();
    ctx.log().info("stopping: {} commands ({} degraded, {} held), {} late samples, {} steps dropped ({} window "
                   "moves), {} refused, {} reader deadline misses, {} superseded local controls, {} resend requests, "
                   "{} write failures, {} foreign samples ({} intrusions)",
                   n.published, n.degraded, n.held, n.late, n.dropped, n.window_moves, ctx.refused(),
                   locals.requested_deadline_missed_total(), n.superseded, n.resend_requests, ctx.write_failures(),
                   mems.foreign() + locals.foreign(), ctx.intrusions());
    ctx.report_written(tdds::topic::command, n.published);
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    return exit_on_error("tsmpc-blender", e);
  }
}
