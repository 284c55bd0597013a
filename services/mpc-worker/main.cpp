// tsmpc-mpc-worker --region N: one local MPC of the core (tsmpc::loop::WorkerMpc), with live
// swap and hot standby (docs/operations.md). What it answers, hands over and retires is
// tsmpc::loop::Handover's decision; this file wires both to DDS.
#include <atomic>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <mutex>

#include "service_util.hpp"
#include "proc/exit_code.hpp"

#include "control/mpc.hpp"
#include "loop/handover.hpp"
#include "loop/worker_mpc.hpp"

namespace tdds = tsmpc::dds;
namespace deploy = tsmpc::deploy;
namespace control = tsmpc::control;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

constexpr int kPrimaryStrength = 10;  // the default --strength

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-mpc-worker: one local MPC of the TSMPC, answers every plant state with a local control"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path, tuning_path, controller_id;
  int region = 0, strength = kPrimaryStrength;
  int expect_readers = -1;  // the deployment's (deploy/deployment.hpp)
  bool takeover = false, allow_foreign = false;
  double takeover_timeout_s = 5.0;
  app.add_option("--system", system_path, "System configuration (YAML)")->required()->check(CLI::ExistingFile);
  app.add_option("--region", region, "Region 1..V, the model's vertex (deploy/models/)")->required()->check(CLI::Range(1, deploy::kMaxRegions));
  app.add_option("--tuning", tuning_path, "Tuning file (tsmpc-tune output); default: the system file's tuning")
      ->check(CLI::ExistingFile);
  app.add_flag("--allow-foreign-tuning", allow_foreign, "Use a tuning file derived for another configuration");
  app.add_option("--strength", strength, "Ownership strength of the LocalControl writer (higher wins)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  app.add_option("--controller-id", controller_id, "Controller id (default: <method>-r<region>-<pid>)");
  app.add_option("--expect-readers", expect_readers, derived_help("LocalControl readers to wait for (blender, recorder)"))
      ->check(CLI::Range(0, 64));
  app.add_flag("--takeover", takeover,
               "Join a running loop: ask the region's owner for a step boundary and answer from it on");
  app.add_option("--takeover-timeout", takeover_timeout_s,
                 "--takeover: seconds to wait for the owner's grant before taking over alone")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    control::SystemConfig cfg = load_system(system_path, o);
    if (region > cfg.model->nv())
      throw control::ConfigError("--region " + std::to_string(region) + ": the model '" + cfg.model->name() + "' of " +
                                 system_path + " has " + std::to_string(cfg.model->nv()) + " vertices (regions 1.." +
                                 std::to_string(cfg.model->nv()) + ")");
    const deploy::Deployment dep = deployment_of(o);
    expect_readers = or_derived(expect_readers, dep.loop_readers(tdds::topic::local_control));
    if (!tuning_path.empty()) cfg.tuning = control::load_tuning_file(tuning_path, cfg, allow_foreign);
    const control::RegionTuning& tuning = cfg.tuning.regions[static_cast<std::size_t>(region - 1)];
    if (controller_id.empty())
      controller_id = cfg.tuning.method + "-r" + std::to_string(region) + "-" + std::to_string(::getpid());
    control::LocalMpc mpc(control::make_local_problem(cfg, tuning), cfg.qp);  // configure (not real-time)
    mpc.activate();

    const std::string name = "mpc-worker-" + std::to_string(region);
    // A second worker of the region (standby, takeover) must not share the primary's ports.
    if (o.participant_id < 0 && (takeover || strength != kPrimaryStrength))
      o.participant_id = tdds::qos::extra_participant_id(o.regions);
    tdds::ServiceContext ctx(name, o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(cfg.scenario.Ts));
    auto part = ctx.participant();
    tdds::Reader<msg::PlantState> states(part, tdds::qos::plant_state_reader(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    tdds::Writer<msg::LocalControl> out(
        part, tdds::qos::local_control_writer(ctx.mode(), ctx.period(), ctx.realtime_loop(), strength, ctx.failover()));
    tdds::Writer<msg::ControllerConfig> config(part, tdds::qos::controller_config_writer());
    tdds::Reader<msg::RunEvent> events(part, tdds::qos::run_event_reader());
    // Admin topics: reliable and durable like the run events (a request written before a
    // reader matched still reaches it); request ids make every handler idempotent.
    tdds::Reader<msg::AdminRequest> admin_in(part, tdds::qos::run_event_reader());
    tdds::Reader<msg::AdminReply> replies_in(part, tdds::qos::run_event_reader());
    tdds::Writer<msg::AdminReply> admin_out(part, tdds::qos::run_event_writer());
    tdds::Writer<msg::AdminRequest> requests_out(part, tdds::qos::run_event_writer());

    const msg::ControllerConfig cc = tsmpc::loop::controller_config(cfg, region, controller_id, strength,
                                                                    tuning_path.empty() ? system_path : tuning_path);
    ctx.checked_write(config.write(cc), "controller_config", 0);  // durable: the recorder and late joiners get it
    ctx.log().info("region {} controller {} ({}, Nc {}, Np {}), strength {}, domain {}, mode {}{}", region,
                   controller_id, cfg.tuning.method, tuning.nc, tuning.np, strength, o.domain,
                   tdds::to_string(ctx.mode()), takeover ? ", taking over" : "");

    if (!ctx.wait_until([&] { return states.matched() >= dep.loop_writers(tdds::topic::plant_state) &&
                                   out.matched_in_deployment() >= expect_readers; },
                        {&states.condition(fdds::StatusMask::subscription_matched()), &out.condition(matched_mask())},
                        seconds(o.startup_timeout_s))) {
      if (sig.requested()) return to_int(ExitCode::ok);
      ctx.log().error("start-up timeout: plant matched {}, local-control readers {}/{}", states.matched(),
                      out.matched_in_deployment(), expect_readers);
      return to_int(ExitCode::startup_timeout);
    }

    // The MPC and the writers under the handover's decisions; every write is checked (ctx).
    ContextReporter reporter(ctx);
    tsmpc::loop::WorkerMpc solver(mpc, static_cast<uint8_t>(region), controller_id, strength);
    std::atomic<uint64_t> written{0};  // local controls written, answers and resends (report_written)
    tsmpc::loop::Handover::Outputs io{
        [&](const msg::PlantState& st) -> const msg::LocalControl& {
          if (!ctx.has_run_id()) ctx.set_run_id(st.run_id().to_string());
          const msg::LocalControl& a = solver.answer(st, reporter);
          if (ctx.checked_write(out.write(a), "local_control", st.step())) written.fetch_add(1, std::memory_order_relaxed);
          return a;
        },
        [&](const msg::LocalControl& a) {
          if (ctx.checked_write(out.write(a), "local_control (resend)", a.step()))
            written.fetch_add(1, std::memory_order_relaxed);
        },
        [&](const msg::AdminRequest& rq) {
          ctx.checked_write(requests_out.write(rq), "admin handover request", rq.step());
        },
        [&](const msg::AdminReply& r) { ctx.checked_write(admin_out.write(r), "admin reply", r.last_step()); }};
    const bool realtime = ctx.mode() == Mode::realtime;
    tsmpc::loop::Handover ho({cc, name, realtime, takeover, takeover_timeout_s, o.exit_on_stop}, io, reporter);

    // The states are handled on the receive thread (tdds::DataCallback: one wake-up per state);
    // this thread handles the control plane (grants, admin requests, events, the join timeout).
    // Both run under `lock`.
    std::mutex lock;
    fdds::GuardCondition wake;  // the handler changed something this thread waits on
    StepTracker steps(ctx.mode());
    const tdds::MessageSizes sizes = tsmpc::loop::message_sizes(*cfg.model);
    msg::PlantState s = sample_buffer<msg::PlantState>();  // taken into, never allocating
    auto hot = states.on_data(lock, [&] {  // per-step path: yes (docs/architecture.md; Handover, WorkerMpc)
      while (!ho.retired() && take_state(states, steps, ctx, sizes, s)) ho.state(s);
      if (ho.end_of_batch(Clock::now())) wake.set_trigger_value(true);
    });  // before READY (a joiner's first states wait for the next one)
    ctx.ready("controller " + controller_id + " strength " + std::to_string(strength) + ", local control readers " +
              std::to_string(out.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(wake);
    w.attach(events.condition());
    w.attach(admin_in.condition());
    w.attach(replies_in.condition());
    w.attach(hot.failed());
    // Lockstep: the loop pauses while a step waits (a failover waits out the dead owner's lease)
    // and the live controllers write nothing meanwhile, so their liveliness, asserted only by
    // writes, would run out with the dead one's. An idle worker asserts it every lease/4, under
    // `lock`: a handler hung mid-step stops it, so a hung controller still loses its region.
    // Realtime needs none: states come every period; nor does a deployment without failover.
    const auto keepalive = std::chrono::duration_cast<Clock::duration>(tdds::qos::local_control_lease(ctx.mode(), ctx.period()) / 4);
    while (!sig.requested()) {
      std::optional<Clock::time_point> until;
      {
        std::lock_guard g(lock);
        if (ho.finished()) break;
        until = ho.deadline();
      }
      const Clock::duration idle = realtime ? Clock::duration(std::chrono::seconds(1)) : keepalive;
      w.wait(until ? std::clamp<Clock::duration>(*until - Clock::now(), Clock::duration::zero(), idle) : idle);
      wake.set_trigger_value(false);
      hot.rethrow_if_failed();
      std::lock_guard g(lock);
      if (!realtime && o.failover) out.assert_liveliness();
      msg::AdminReply rp;
      while (replies_in.take(rp)) ho.reply(rp);
      ho.tick(Clock::now());
      msg::RunEvent e;
      while (events.take(e))  // only the plant's and the blender's own participants speak for them (admission.hpp)
        if (part->announced_as(events.last_writer(), e.source().to_string())) ho.event(e);
      msg::AdminRequest rq;
      while (admin_in.take(rq)) ho.request(rq);
    }
    hot.stop();  // from here on this thread alone
    if (ho.retired()) {
      out.wait_acked(std::chrono::milliseconds(1000));
      ho.send_retired();
      admin_out.wait_acked(std::chrono::milliseconds(1000));
    }
    ctx.log().info("stopping: {} local controls published ({} not solved, {} written again), {} stale states "
                   "skipped (realtime), {} refused, {} write failures, {} foreign samples ({} intrusions)",
                   solver.answered(), solver.failed(), ho.resent(), ho.skipped(), ctx.refused(), ctx.write_failures(),
                   states.foreign(), ctx.intrusions());
    ctx.report_written(tdds::topic::local_control, written.load());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    return exit_on_error("tsmpc-mpc-worker", e);
  }
}
