// tsmpc-mpc-worker --region N: one local MPC of the core (control::LocalMpc). A pure function of
// each PlantState sample (apart from the QP warm start, which does not change the solution).
#include <unistd.h>

#include <cstdio>

#include "service_util.hpp"

#include "control/mpc.hpp"

namespace tdds = tsmpc::dds;
namespace control = tsmpc::control;
namespace qp = tsmpc::qp;
using namespace tsmpc::svc;
namespace fdds = eprosima::fastdds::dds;

static msg::Method method_of(const std::string& m) {
  if (m == "analytical") return msg::Method::METHOD_ANALYTICAL;
  if (m == "manual") return msg::Method::METHOD_MANUAL;
  return msg::Method::METHOD_METAHEURISTIC;  // pso, gwo, ...
}

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-mpc-worker: one local MPC of the TSMPC, answers every plant state with a local control"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path, tuning_path, controller_id;
  int region = 0, strength = 10, expect_readers = 2;
  app.add_option("--system", system_path, "System configuration (YAML)")->required()->check(CLI::ExistingFile);
  app.add_option("--region", region, "Region 1..4 (OA1..OA4)")->required()->check(CLI::Range(1, 4));
  app.add_option("--tuning", tuning_path, "Tuning file (tsmpc-tune output); default: the system file's tuning")
      ->check(CLI::ExistingFile);
  app.add_option("--strength", strength, "Ownership strength of the LocalControl writer (higher wins)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  app.add_option("--controller-id", controller_id, "Controller id (default: <method>-r<region>-<pid>)");
  app.add_option("--expect-readers", expect_readers, "LocalControl readers to wait for (blender, recorder)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    control::SystemConfig cfg = load_system(system_path);
    if (!tuning_path.empty()) cfg.tuning = control::load_tuning_file(tuning_path);
    const control::RegionTuning& tuning = cfg.tuning.regions[static_cast<std::size_t>(region - 1)];
    if (controller_id.empty())
      controller_id = cfg.tuning.method + "-r" + std::to_string(region) + "-" + std::to_string(::getpid());
    control::LocalMpc mpc(control::make_local_problem(cfg, tuning), cfg.qp);  // configure (not real-time)
    mpc.activate();

    const std::string name = "mpc-worker-" + std::to_string(region);
    tdds::ServiceContext ctx(name, o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(cfg.scenario.Ts));
    auto part = ctx.participant();
    tdds::Reader<msg::PlantState> states(part, tdds::qos::plant_state_reader(ctx.mode(), ctx.period()));
    tdds::Writer<msg::LocalControl> out(part, tdds::qos::local_control_writer(ctx.mode(), ctx.period(), strength));
    tdds::Writer<msg::ControllerConfig> config(part, tdds::qos::controller_config_writer());
    EventWatcher events(part);

    msg::ControllerConfig cc;
    cc.region(static_cast<uint8_t>(region));
    cc.controller_id(controller_id);
    cc.method(method_of(cfg.tuning.method));
    cc.nc(static_cast<uint16_t>(tuning.nc));
    cc.np(static_cast<uint16_t>(tuning.np));
    cc.ts(cfg.scenario.Ts);
    cc.lambda(std::vector<double>(tuning.lambda.data(), tuning.lambda.data() + tuning.lambda.size()));
    cc.strength(strength);
    cc.tuning_file(tuning_path.empty() ? system_path : tuning_path);
    config.write(cc);  // durable: the blender/recorder/late joiners get it
    ctx.log().info("region {} controller {} ({}, Nc {}, Np {}), strength {}, domain {}, mode {}", region,
                   controller_id, cfg.tuning.method, tuning.nc, tuning.np, strength, o.domain,
                   tdds::to_string(ctx.mode()));
    ctx.event(msg::RunEventKind::EVENT_CONTROLLER_CHANGE, 0,
              "region " + std::to_string(region) + " controller " + controller_id + " up (strength " +
                  std::to_string(strength) + ")");

    if (!ctx.wait_until([&] { return states.matched() >= 1 && out.matched() >= expect_readers; },
                        {&states.condition(fdds::StatusMask::subscription_matched()), &out.condition(matched_mask())},
                        seconds(o.startup_timeout_s))) {
      if (sig.requested()) return 0;
      ctx.log().error("start-up timeout: plant matched {}, local-control readers {}/{}", states.matched(),
                      out.matched(), expect_readers);
      return 3;
    }
    states.condition(fdds::StatusMask::data_available());
    ctx.ready("local control readers " + std::to_string(out.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(states.condition());
    w.attach(events.condition());
    StepTracker steps(ctx.mode());
    uint64_t published = 0, failed = 0;
    control::LocalControl lc;
    msg::LocalControl m;
    m.region(static_cast<uint8_t>(region));
    m.controller_id(controller_id);
    m.strength(strength);
    while (!sig.requested()) {
      w.wait_forever();
      msg::PlantState s;
      while (states.take(s)) {
        if (auto bad = tdds::invalid(s)) { ctx.refuse(tdds::topic::plant_state, s.step(), *bad); continue; }
        if (auto bad = steps.accept(s.step())) { ctx.refuse(tdds::topic::plant_state, s.step(), *bad); continue; }
        if (ctx.run_id().empty()) ctx.set_run_id(s.run_id().to_string());
        const control::MpcInput in{to_vec<6>(s.x()), to_vec<6>(s.x_prev()), to_vec<3>(s.u_prev()),
                                   to_vec<3>(s.y_des())};
        const control::UpdateStatus st = mpc.update(in, lc);
        if (st != control::UpdateStatus::Ok) {
          ++failed;
          ctx.event(msg::RunEventKind::EVENT_FAULT, s.step(),
                    std::string("local MPC: ") + control::to_string(st) + " (" + qp::to_string(lc.qp_status) +
                        "), holding u(k-1)");
        }
        m.run_id(s.run_id());
        m.step(s.step());
        m.u(to_arr<3>(lc.u));
        m.du(to_arr<3>(lc.du));
        m.qp_status(static_cast<int32_t>(lc.qp_status));
        m.iterations(static_cast<uint32_t>(lc.iterations));
        m.solve_us(lc.solve_us);
        out.write(m);
        ++published;
      }
      if (events.poll() && o.exit_on_stop) break;
    }
    ctx.log().info("stopping: {} local controls published ({} not solved), {} refused", published, failed,
                   ctx.refused());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-mpc-worker: error: %s\n", e.what());
    return 1;
  }
}
