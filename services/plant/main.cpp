// tsmpc-plant: owns the scenario and the run id. Which command is applied when is the decision of
// tsmpc::loop::StepClock, the integration tsmpc::loop::PlantModel's; this file wires them to DDS.
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "proc/cli.hpp"
#include "service_util.hpp"
#include "proc/exit_code.hpp"

#include "loop/plant_model.hpp"
#include "loop/run_model.hpp"
#include "loop/step_clock.hpp"
#include "recording/run_config.hpp"

namespace tdds = tsmpc::dds;
namespace deploy = tsmpc::deploy;
namespace control = tsmpc::control;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-plant: the system file's plant (CVODE on its model's dynamics), owner of the scenario and the run id"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path, run_id;
  // Unset: the deployment's (deploy/deployment.hpp), every other loop service's READY and every
  // loop reader of the states, once the model says how many regions it has.
  std::optional<std::string> wait_for;
  int steps_override = -1, expect_readers = -1;
  double step_timeout_s = 10.0;
  std::string late_commands = "never-applied";
  app.add_option("--system", system_path, "System configuration (YAML): model, scenario, integrator")
      ->required()->check(CLI::ExistingFile);
  app.add_option("--run-id", run_id, "Run id (default: run-<UTC time>-<pid>-<n>)");
  app.add_option("--steps", steps_override, "Number of samples (overrides scenario.steps)")->check(tsmpc::cli::at_least(1));
  app.add_option("--wait-for", wait_for,
                 derived_help("Services whose ready event starts the run (comma-separated; '' = none)"));
  app.add_option("--expect-readers", expect_readers,
                 derived_help("PlantState readers of this deployment to wait for (a foreign reader does not count)"))
      ->check(CLI::Range(0, 128));
  app.add_option("--step-timeout", step_timeout_s, "Lockstep: seconds to wait for a command before a fault")
      ->check(CLI::Range(0.01, 3600.0))
      ->capture_default_str();
  app.add_option("--late-commands", late_commands,
                 "Realtime: a command for a step already closed is counted late and never-applied, or "
                 "held-if-newer (held from then on if newer than the command held; docs/network.md)")
      ->check(CLI::IsMember({"never-applied", "held-if-newer"}))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    const control::SystemConfig cfg = load_system(system_path, o);
    const deploy::Deployment dep = deployment_of(o);
    if (!wait_for) wait_for = deploy::join(dep.ready_wait_list("plant"));
    expect_readers = or_derived(expect_readers, dep.loop_readers(tdds::topic::plant_state));
    const auto& sc = cfg.scenario;
    const int n = steps_override > 0 ? steps_override : sc.steps;
    if (run_id.empty()) run_id = tsmpc::loop::new_run_id(std::time(nullptr), ::getpid(), std::random_device{}() % 10000);
    if (run_id.size() > 64) throw std::invalid_argument("--run-id longer than 64 characters");
    tdds::ServiceContext ctx("plant", o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(sc.Ts));
    ctx.set_run_id(run_id);
    const bool realtime = ctx.mode() == Mode::realtime;
    const double period_s = std::chrono::duration<double>(ctx.period()).count();
    if (realtime && !tsmpc::loop::StepClock::period_fits(period_s, sc.Ts))  // bad input: exit 2 (exit_on_error)
      throw std::invalid_argument(fmt::format(
          "realtime --period {} s differs from the scenario's Ts {} s ({}): the controllers are discretised at Ts, so "
          "the plant integrates exactly one Ts per wall-clock tick. Use a system configuration whose scenario.Ts is "
          "the period (e.g. deploy/config/paper-step-1ms.yaml for 1 ms) or omit --period.", period_s, sc.Ts, system_path));
    auto part = ctx.participant();
    tdds::Writer<msg::PlantState> out(part, tdds::qos::plant_state_writer(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    tdds::Reader<msg::Command> cmds(part, tdds::qos::command_reader(ctx.mode(), ctx.period(), ctx.realtime_loop()));
    tdds::Writer<msg::RunInfo> info_w(part, tdds::qos::run_info_writer());
    EventWatcher events(part);
    // Checked: a failed state write is counted in the stop event's write_failures.
    tsmpc::loop::PlantModel model(cfg, run_id,
                                  [&](const msg::PlantState& s) { ctx.checked_write(out.write(s), "plant_state", s.step()); });

    msg::RunInfo info;
    info.run_id(run_id);
    info.mode(tdds::to_string(ctx.mode()));
    info.scenario(sc.name.substr(0, 128));
    info.steps(static_cast<uint32_t>(n));
    info.ts(sc.Ts);
    info.period(realtime ? period_s : 0.0);
    info.started_at(tdds::iso_now_utc());
    const tsmpc::recording::RunConfig run_config{.system_file = cfg.source,
                                                 .mode = tdds::to_string(ctx.mode()),
                                                 .steps = n,
                                                 .ts = sc.Ts,
                                                 .period = info.period(),
                                                 .tuning_method = cfg.tuning.method,
                                                 .system_yaml = cfg.source_text,
                                                 .model_name = cfg.model->name(),
                                                 .model_sha256 = cfg.model->sha256(),
                                                 .model_yaml = cfg.model->text()};
    info.config_json(run_config.to_json(tsmpc::recording::kRunInfoConfigJsonLimit));
    tsmpc::loop::describe(*cfg.model, info);
    if (!info_w.write(info)) throw std::runtime_error("cannot publish RunInfo (write failed)");

    std::vector<std::string> expected;  // --wait-for, comma-separated
    std::stringstream wait_list(*wait_for);
    for (std::string item; std::getline(wait_list, item, ',');) if (!item.empty()) expected.push_back(item);
    ctx.log().info("run {}: '{}' {} steps, Ts {} s, mode {}{}, domain {}; waiting for {} services", run_id, sc.name, n,
                   sc.Ts, tdds::to_string(ctx.mode()),
                   realtime ? fmt::format(" period {} ms", ctx.period().count() / 1e6) : std::string(), o.domain,
                   expected.size());
    // The --wait-for services not ready yet: a READY counts only from the service's own
    // participant (dds/run_events.hpp), so no other participant can start the run.
    auto missing = [&] { return events.missing(expected); };
    auto all_ready = [&] {
      events.poll();
      return missing().empty() && out.matched_in_deployment() >= expect_readers &&
             cmds.matched() >= dep.loop_writers(tdds::topic::command);
    };
    if (!ctx.wait_until(all_ready,
                        {&events.condition(), &out.condition(matched_mask()),
                         &cmds.condition(fdds::StatusMask::subscription_matched())},
                        seconds(o.startup_timeout_s))) {
      if (sig.requested()) return to_int(ExitCode::ok);
      ctx.log().error("start-up timeout: not ready:{}; state readers {}/{}, command writers {}; {} events of "
                      "participants not announcing their source ignored",
                      missing(), out.matched_in_deployment(), expect_readers, cmds.matched(), events.unannounced());
      ctx.event(msg::RunEventKind::EVENT_FAULT, 0, "start-up timeout, not ready:" + missing());
      // The run it announced is over at 0 steps: the recorder closes it, and every service
      // that sees the stop leaves.
      ctx.event(msg::RunEventKind::EVENT_STOP, 0,
                nlohmann::json({{"steps", 0}, {"startup_timeout", true}, {"not_ready", missing()}}).dump());
      ctx.flush();
      return to_int(ExitCode::startup_timeout);
    }
    // Commands only from the blender whose READY started the run (admission.hpp).
    if (const auto b = events.ready_participant("blender")) cmds.bind_to(*b);
    ctx.event(msg::RunEventKind::EVENT_START, 0, "run " + run_id + " started (" + tdds::to_string(ctx.mode()) + ")");

    ContextReporter reporter(ctx);
    tsmpc::loop::StepClock clock(
        {realtime, static_cast<uint32_t>(n), run_id, ctx.period(), step_timeout_s, sc.u_prev0, tdds::topic::command,
         late_commands == "held-if-newer" ? tsmpc::loop::LateCommand::held_if_newer
                                          : tsmpc::loop::LateCommand::never_applied},
        model, reporter);
    const tdds::MessageSizes sizes = tsmpc::loop::message_sizes(*cfg.model);
    msg::Command cmd = sample_buffer<msg::Command>();  // taken into, never allocating
    auto take_commands = [&] {  // the commands that arrived (receive thread)
      while (cmds.take(cmd)) clock.command(cmd, tdds::invalid(cmd, sizes));
    };

    // Both modes: u(k) is applied on the receive thread as soon as it arrives (tdds::DataCallback:
    // one wake-up per command; lockstep also writes state k+1 there). This thread watches the
    // time: lockstep the step timeout; realtime the ticks, once per period (it ends a period whose
    // u(k) never came and publishes the state).
    std::mutex lock;
    fdds::GuardCondition finished;
    auto hot = cmds.on_data(lock, [&] {  // per-step path: yes (docs/architecture.md; StepClock, PlantModel)
      take_commands();
      const bool ended = realtime ? clock.realtime_command() : clock.lockstep_step(Clock::now());
      if (ended) finished.set_trigger_value(true);
    });
    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(finished);
    w.attach(hot.failed());
    auto locked = [&](auto f) {
      std::lock_guard g(lock);
      return f();
    };
    locked([&] { clock.start(Clock::now()); });  // lockstep: state 0
    while (!sig.requested() && !finished.get_trigger_value()) {
      // Lockstep: none once ended or timed out. Realtime: none once over.
      const auto due = locked([&] { return realtime ? clock.realtime_due() : clock.lockstep_due(Clock::now()); });
      if (!due) break;
      w.wait(*due - Clock::now());
      hot.rethrow_if_failed();
      if (realtime && Clock::now() >= *due) locked([&] { clock.realtime_tick(Clock::now()); });
    }
    hot.stop();  // from here on this thread alone
    const uint32_t k = clock.step();
    const auto& c = clock.counts();
    const double wall = std::chrono::duration<double>(Clock::now() - clock.started()).count();
    nlohmann::json fin = {{"steps", k}, {"wall_s", wall}, {"steps_per_s", wall > 0 ? k / wall : 0.0},
                          {"final_state", std::vector<double>(model.x().data(), model.x().data() + model.x().size())},
                          {"late_commands", c.late}, {"missed_commands", c.missed}, {"degraded_commands", c.degraded},
                          {"on_time_commands", c.on_time}, {"overruns", c.overruns}, {"states_published", k},
                          {"write_failures", ctx.write_failures()}, {"period_s", info.period()}, {"refused", ctx.refused()},
                          {"foreign_commands", cmds.foreign()}, {"intrusions", ctx.intrusions()}, {"fault", clock.fault()},
                          {"interrupted", sig.requested()}};
    ctx.report_written(tdds::topic::plant_state, k);
    ctx.event(msg::RunEventKind::EVENT_STOP, k, fin.dump());
    ctx.log().info("run {} ended after {} steps in {:.3f} s ({:.4g} steps/s); missed {}, late {}, degraded {}, "
                   "overruns {}, write failures {}, refused {}",
                   run_id, k, wall, wall > 0 ? k / wall : 0.0, c.missed, c.late, c.degraded, c.overruns,
                   ctx.write_failures(), ctx.refused());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return to_int(clock.fault() ? ExitCode::run_fault : ExitCode::ok);
  } catch (const std::exception& e) {
    return exit_on_error("tsmpc-plant", e);
  }
}
