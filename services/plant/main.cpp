// tsmpc-plant: owns the scenario and the run id; integrates the nonlinear plant with the core's
// CVODE plant over each sample with the received command held, and publishes the plant state.
// Lockstep: publish x(k), wait for u(k), integrate. Realtime: a wall-clock timer with period
// --period, which must equal the scenario's Ts (the controllers are discretised at Ts; a
// different period would be a model mismatch, so it is refused): state k is published at tick k
// (t_start + k P); u(k) is applied as soon as it arrives, and if it has not arrived by tick k+1
// the latest command received is held (counted, deadline_miss event). Each tick integrates P of
// simulated time, i.e. the plant runs in real time. The plant never blocks on a missing command.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "service_util.hpp"

#include "control/plant.hpp"
#include "recording/run_config.hpp"

namespace tdds = tsmpc::dds;
namespace control = tsmpc::control;
namespace qp = tsmpc::qp;
using namespace tsmpc::svc;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

static std::string make_run_id() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  std::random_device rd;
  return std::string("run-") + buf + "-" + std::to_string(::getpid()) + "-" + std::to_string(rd() % 10000);
}

static std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-plant: the QTW attitude plant (CVODE), owner of the scenario and the run id"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path, run_id;
  std::string wait_for = "estimator,mpc-worker-1,mpc-worker-2,mpc-worker-3,mpc-worker-4,blender,recorder";
  int steps_override = -1, expect_readers = 7;  // estimator, 4 workers, blender, recorder
  double step_timeout_s = 10.0;
  app.add_option("--system", system_path, "System configuration (YAML): vehicle, scenario, integrator")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--run-id", run_id, "Run id (default: run-<UTC time>-<pid>-<n>)");
  app.add_option("--steps", steps_override, "Number of samples (overrides scenario.steps)")->check(CLI::PositiveNumber);
  app.add_option("--wait-for", wait_for, "Services whose ready event starts the run (comma-separated; '' = none)")
      ->capture_default_str();
  app.add_option("--expect-readers", expect_readers, "PlantState readers of this deployment to wait for (a foreign reader does not count)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_option("--step-timeout", step_timeout_s, "Lockstep: seconds to wait for a command before a fault")
      ->check(CLI::Range(0.01, 3600.0))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    const control::SystemConfig cfg = load_system(system_path);
    const auto& sc = cfg.scenario;
    const int n = steps_override > 0 ? steps_override : sc.steps;
    if (run_id.empty()) run_id = make_run_id();
    if (run_id.size() > 64) throw std::invalid_argument("--run-id longer than 64 characters");
    tdds::ServiceContext ctx("plant", o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(sc.Ts));
    ctx.set_run_id(run_id);
    const bool realtime = ctx.mode() == Mode::realtime;
    if (realtime) {
      const double period_s = std::chrono::duration<double>(ctx.period()).count();
      if (std::abs(period_s - sc.Ts) > 1e-9 * std::max(1.0, sc.Ts)) {
        std::fprintf(stderr,
                     "tsmpc-plant: error: realtime --period %g s differs from the scenario's Ts %g s (%s): the "
                     "controllers are discretised at Ts, so the plant integrates exactly one Ts per wall-clock tick. "
                     "Use a system configuration whose scenario.Ts is the period (e.g. "
                     "deploy/config/paper-step-1ms.yaml for 1 ms) or omit --period.\n",
                     period_s, sc.Ts, system_path.c_str());
        return 2;
      }
    }
    auto part = ctx.participant();
    tdds::Writer<msg::PlantState> out(part, tdds::qos::plant_state_writer(ctx.mode(), ctx.period()));
    tdds::Reader<msg::Command> cmds(part, tdds::qos::command_reader(ctx.mode(), ctx.period()));
    tdds::Writer<msg::RunInfo> info_w(part, tdds::qos::run_info_writer());
    EventWatcher events(part);
    control::CvodePlant plant(cfg.vehicle, cfg.integrator);

    msg::RunInfo info;
    info.run_id(run_id);
    info.mode(tdds::to_string(ctx.mode()));
    info.scenario(sc.name.substr(0, 128));
    info.steps(static_cast<uint32_t>(n));
    info.ts(sc.Ts);
    info.period(realtime ? std::chrono::duration<double>(ctx.period()).count() : 0.0);
    info.started_at(tdds::iso_now_utc());
    const tsmpc::recording::RunConfig run_config{.system_file = cfg.source,
                                                 .mode = tdds::to_string(ctx.mode()),
                                                 .steps = n,
                                                 .ts = sc.Ts,
                                                 .period = info.period(),
                                                 .tuning_method = cfg.tuning.method,
                                                 .system_yaml = cfg.source_text};
    info.config_json(run_config.to_json(tsmpc::recording::kRunInfoConfigJsonLimit));
    if (!info_w.write(info)) throw std::runtime_error("cannot publish RunInfo (write failed)");

    const auto expected = split(wait_for);
    ctx.log().info("run {}: '{}' {} steps, Ts {} s, mode {}{}, domain {}; waiting for {} services", run_id, sc.name, n,
                   sc.Ts, tdds::to_string(ctx.mode()),
                   realtime ? fmt::format(" period {} ms", ctx.period().count() / 1e6) : std::string(), o.domain,
                   expected.size());
    auto all_ready = [&] {
      events.poll();
      for (const auto& s : expected)
        if (!events.ready().count(s)) return false;
      return out.matched_in_deployment() >= expect_readers && cmds.matched() >= 1;
    };
    if (!ctx.wait_until(all_ready,
                        {&events.condition(), &out.condition(matched_mask()),
                         &cmds.condition(fdds::StatusMask::subscription_matched())},
                        seconds(o.startup_timeout_s))) {
      if (sig.requested()) return 0;
      std::string missing;
      for (const auto& s : expected)
        if (!events.ready().count(s)) missing += " " + s;
      ctx.log().error("start-up timeout: not ready:{}; state readers {}/{}, command writers {}", missing,
                      out.matched_in_deployment(), expect_readers, cmds.matched());
      ctx.event(msg::RunEventKind::EVENT_FAULT, 0, "start-up timeout, not ready:" + missing);
      ctx.flush();
      return 3;
    }
    // Commands only from the blender whose READY started the run (admission.hpp).
    if (const auto b = events.ready_participant("blender")) cmds.bind_to(*b);
    cmds.condition(fdds::StatusMask::data_available());  // realtime: the service thread takes them
    ctx.event(msg::RunEventKind::EVENT_START, 0, "run " + run_id + " started (" + tdds::to_string(ctx.mode()) + ")");

    control::Vec6 x = sc.x0, x_prev = sc.x0;
    control::Vec3 u_prev = sc.u_prev0;
    control::Vec3 u_latest = sc.u_prev0;            // realtime: newest command received (any step)
    std::optional<uint32_t> latest_step;            // its step
    uint64_t late = 0, missed = 0, degraded = 0, write_failures = 0, overruns = 0, on_time = 0;
    const auto period = std::chrono::duration_cast<Clock::duration>(ctx.period());
    const auto t_start = Clock::now();
    int k = 0;
    bool fault = false;
    msg::PlantState s;
    s.run_id(run_id);
    auto publish_state = [&] {
      s.step(static_cast<uint32_t>(k));
      s.t(k * sc.Ts);
      s.x(to_arr<6>(x));
      s.x_prev(to_arr<6>(x_prev));
      s.u_prev(to_arr<3>(u_prev));
      s.y_des(to_arr<3>(sc.reference_at(k)));
      if (out.write(s)) return;
      ++write_failures;
      if (write_failures <= 20 || write_failures % 1000 == 0)
        ctx.log().error("step {}: PlantState write() failed [{} failures]", k, write_failures);
      ctx.event(msg::RunEventKind::EVENT_FAULT, static_cast<uint32_t>(k), "plant_state write() failed");
    };
    // Takes the commands that arrived; u_k is set when u(k) is among them.
    auto take_commands = [&](std::optional<control::Vec3>& u_k) {
      msg::Command c;
      while (cmds.take(c)) {
        if (auto bad = tdds::invalid(c)) { ctx.refuse(tdds::topic::command, c.step(), *bad); continue; }
        if (c.run_id().to_string() != run_id) { ctx.refuse(tdds::topic::command, c.step(), "run id '" + c.run_id().to_string() + "' is not " + run_id); continue; }
        if (c.step() != static_cast<uint32_t>(k)) {
          if (realtime && c.step() < static_cast<uint32_t>(k)) {
            // Late: its period is over, but it is newer than what we hold: it becomes the
            // latest command (held if u(k) does not arrive in time).
            ++late;
            ctx.event(msg::RunEventKind::EVENT_LATE_SAMPLE, c.step(), "command arrived after its period");
            if (!latest_step || c.step() > *latest_step) {
              latest_step = c.step();
              u_latest = to_vec<3>(c.u());
            }
          } else {
            ctx.refuse(tdds::topic::command, c.step(), "step " + std::to_string(c.step()) + " != expected " + std::to_string(k));
          }
          continue;
        }
        if (u_k) { ctx.refuse(tdds::topic::command, c.step(), "duplicate command"); continue; }
        if (c.degraded()) ++degraded;
        u_k = to_vec<3>(c.u());
      }
    };
    auto apply = [&](const control::Vec3& u) {
      x_prev = x;
      x = plant.advance(x, u, sc.Ts);  // realtime: Ts == period, one tick of real time
      u_prev = u;
    };

    if (!realtime) {
      // Lockstep: u(k) is applied and state k+1 written on the receive thread as soon as u(k)
      // arrives (tdds::DataCallback: one wake-up per command); this thread only watches the step
      // timeout and the end of the run.
      std::mutex lock;
      fdds::GuardCondition finished;
      auto last_progress = Clock::now();
      auto hot = cmds.on_data(lock, [&] {
        std::optional<control::Vec3> u_k;
        take_commands(u_k);
        if (!u_k || k >= n || fault) return;
        ++on_time;
        apply(*u_k);
        ++k;
        last_progress = Clock::now();
        if (k < n)
          publish_state();
        else
          finished.set_trigger_value(true);
      });
      tdds::Waiter w;
      w.attach(sig.guard());
      w.attach(finished);
      w.attach(hot.failed());
      {
        std::lock_guard g(lock);
        publish_state();  // state 0
      }
      while (!sig.requested()) {
        Clock::time_point due;
        {
          std::lock_guard g(lock);
          if (k >= n) break;
          due = last_progress + std::chrono::duration_cast<Clock::duration>(seconds(step_timeout_s));
          if (Clock::now() >= due) {
            ctx.log().error("step {}: no command within {} s", k, step_timeout_s);
            ctx.event(msg::RunEventKind::EVENT_FAULT, static_cast<uint32_t>(k), "no command within the step timeout");
            fault = true;
            break;
          }
        }
        w.wait(due - Clock::now());
        hot.rethrow_if_failed();
      }
      hot.stop();  // from here on this thread alone
    }

    tdds::Waiter w;  // realtime: a command arrived
    w.attach(sig.guard());
    w.attach(cmds.condition());
    tdds::Waiter tick_w;  // realtime: the wait for the next tick (commands stay queued meanwhile)
    tick_w.attach(sig.guard());
    for (; realtime && k < n && !sig.requested(); ++k) {
      const auto tick = t_start + k * period;  // state k is due at tick k
      // Integration of step k-1 is done: wait (never busy) for the tick of state k.
      while (!sig.requested() && Clock::now() < tick) tick_w.wait(tick - Clock::now());
      if (sig.requested()) break;
      if (Clock::now() > tick + period / 2) ++overruns;  // state published more than P/2 late
      publish_state();

      // Wait for u(k) until tick k+1; apply it as soon as it is here.
      const auto limit = tick + period;
      std::optional<control::Vec3> u_k;
      while (!sig.requested()) {
        take_commands(u_k);
        if (u_k) break;
        const auto now = Clock::now();
        if (now >= limit) break;
        w.wait(limit - now);
      }
      if (sig.requested()) break;
      if (!u_k) {
        ++missed;
        if (missed <= 20 || missed % 1000 == 0)
          ctx.log().warn("step {}: command missed its period, holding the latest (step {}) [{} missed]", k,
                         latest_step ? std::to_string(*latest_step) : std::string("none"), missed);
        ctx.event(msg::RunEventKind::EVENT_DEADLINE_MISS, static_cast<uint32_t>(k),
                  "command u(k) not received within the period; latest command held");
      } else {
        ++on_time;
        latest_step = static_cast<uint32_t>(k);
        u_latest = *u_k;
      }
      apply(u_k ? *u_k : u_latest);
    }
    const double wall = std::chrono::duration<double>(Clock::now() - t_start).count();
    nlohmann::json fin = {{"steps", k}, {"wall_s", wall}, {"steps_per_s", wall > 0 ? k / wall : 0.0},
                          {"final_state", std::vector<double>(x.data(), x.data() + 6)},
                          {"late_commands", late}, {"missed_commands", missed}, {"degraded_commands", degraded},
                          {"on_time_commands", on_time}, {"overruns", overruns}, {"write_failures", write_failures},
                          {"states_published", k}, {"period_s", info.period()},
                          {"refused", ctx.refused()}, {"foreign_commands", cmds.foreign()},
                          {"intrusions", ctx.intrusions()}, {"fault", fault}, {"interrupted", sig.requested()}};
    ctx.event(msg::RunEventKind::EVENT_STOP, static_cast<uint32_t>(k), fin.dump());
    ctx.log().info("run {} ended after {} steps in {:.3f} s ({:.0f} steps/s); missed {}, late {}, degraded {}, "
                   "overruns {}, write failures {}, refused {}",
                   run_id, k, wall, wall > 0 ? k / wall : 0.0, missed, late, degraded, overruns, write_failures,
                   ctx.refused());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return fault ? 4 : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-plant: error: %s\n", e.what());
    return 1;
  }
}
