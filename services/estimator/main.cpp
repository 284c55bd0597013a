// tsmpc-estimator: premises and memberships of every plant state (common/control memberships()).
#include <cstdio>
#include <mutex>
#include <optional>
#include <vector>

#include "service_util.hpp"
#include "proc/exit_code.hpp"

#include "control/ts_model.hpp"
#include "loop/premise_watch.hpp"

namespace tdds = tsmpc::dds;
namespace deploy = tsmpc::deploy;
namespace control = tsmpc::control;
namespace qp = tsmpc::qp;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;  // first: blocks SIGINT/SIGTERM before any thread exists
  CLI::App app{"tsmpc-estimator: publishes the T-S memberships of every plant state"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path;
  int expect_readers = -1;
  app.add_option("--system", system_path, "System configuration (YAML), e.g. deploy/config/paper-step.yaml")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--expect-readers", expect_readers, derived_help("Membership readers to wait for (blender, recorder)"))
      ->check(CLI::Range(0, 64));
  tdds::parse_or_exit(app, argc, argv);

  try {
    const control::SystemConfig cfg = load_system(system_path, o);
    const deploy::Deployment dep = deployment_of(o);
    expect_readers = or_derived(expect_readers, dep.loop_readers(tdds::topic::membership));
    const control::MembershipMap memberships(*cfg.model);  // the per-step premises, compiled once
    const tdds::MessageSizes sizes = tsmpc::loop::message_sizes(*cfg.model);
    tdds::ServiceContext ctx("estimator", o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(cfg.scenario.Ts));
    auto part = ctx.participant();
    tdds::Reader<msg::PlantState> states(part, tdds::qos::plant_state_reader(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    tdds::Writer<msg::Membership> out(part, tdds::qos::membership_writer(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    EventWatcher events(part);

    ctx.log().info("domain {}, mode {}, waiting for the plant and {} membership readers", o.domain,
                   tdds::to_string(ctx.mode()), expect_readers);
    if (!ctx.wait_until([&] { return states.matched() >= dep.loop_writers(tdds::topic::plant_state) &&
                                   out.matched_in_deployment() >= expect_readers; },
                        {&states.condition(fdds::StatusMask::subscription_matched()), &out.condition(matched_mask())},
                        seconds(o.startup_timeout_s))) {
      if (sig.requested()) return to_int(ExitCode::ok);
      ctx.log().error("start-up timeout: plant matched {}, membership readers {}/{}", states.matched(),
                      out.matched_in_deployment(), expect_readers);
      return to_int(ExitCode::startup_timeout);
    }
    // The hot path runs on the receive thread (tdds::DataCallback): one wake-up per state.
    std::mutex lock;
    StepTracker steps(ctx.mode());
    uint64_t published = 0, skipped = 0;
    const bool realtime = ctx.mode() == Mode::realtime;
    // Buffers of the largest model's capacity, reused: the hot path allocates nothing.
    msg::PlantState s = sample_buffer<msg::PlantState>(), newest = sample_buffer<msg::PlantState>();
    bool pending = false;
    msg::Membership mm = sample_buffer<msg::Membership>();
    ContextReporter rep(ctx);
    tsmpc::loop::PremiseWatch premises;
    auto answer = [&](const msg::PlantState& st) {
      const control::Memberships m = memberships(to_vec<control::StateVec>(st.x()));
      mm.run_id(st.run_id());
      mm.step(st.step());
      to_msg(mm.theta(), m.theta);
      to_msg(mm.mu(), m.mu);
      mm.outside(m.outside());
      if (ctx.checked_write(out.write(mm), "Membership", st.step())) ++published;
      premises.observe(st.step(), m.outside(), m.theta, rep);
    };
    auto on_states = [&] {  // the states reader's callback: per-step path: yes (docs/architecture.md)
      // Lockstep: every state in order. Realtime: only the newest state is worth an answer (an
      // older one's period is over); the skipped ones are counted.
      while (take_state(states, steps, ctx, sizes, s)) {
        if (!ctx.has_run_id()) ctx.set_run_id(s.run_id().to_string());
        if (!realtime) {
          answer(s);
          continue;
        }
        if (pending) ++skipped;
        newest = s;
        pending = true;
      }
      if (pending) answer(newest);
      pending = false;
    };
    auto hot = states.on_data(lock, on_states);  // before READY: no state is written before every service is ready
    ctx.ready("memberships matched " + std::to_string(out.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(events.condition());
    w.attach(hot.failed());
    while (!sig.requested()) {
      w.wait_forever();
      hot.rethrow_if_failed();
      if (events.poll() && o.exit_on_stop) break;
    }
    hot.stop();
    ctx.log().info("stopping: {} memberships published, {} write failures, {} stale states skipped (realtime), "
                   "{} refused, {} step gaps, {} foreign samples ({} intrusions)", published, ctx.write_failures(), skipped,
                   ctx.refused(), steps.gaps(), states.foreign(), ctx.intrusions());
    ctx.report_written(tdds::topic::membership, published);
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    return exit_on_error("tsmpc-estimator", e);
  }
}
