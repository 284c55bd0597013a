// Live swap, hot standby and the deployment files (docs/operations.md). Real processes over real
// DDS, a fixed domain per test (90..93), synchronised on DDS samples and process exits; every
// process started (also the worker tsmpcctl spawns: the test is a child subreaper) is reaped and
// the shared-memory files are cleaned.
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>

#include "control/closed_loop.hpp"
#include "control/config.hpp"
#include "process.hpp"
#include "recording/run_db.hpp"
#include "system_test.hpp"
#ifdef TSMPC_LAUNCH_EXE
#include "compose.hpp"
#endif

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using tsmpc::test::Process;
namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;
namespace control = tsmpc::control;
using Clock = std::chrono::steady_clock;

namespace {

using tsmpc::test::kBin;
using tsmpc::test::kSrc;
using tsmpc::test::kSystem;

// The cmdlines of live processes that mention `--domain D` (our services).
std::vector<std::string> processes_on_domain(int domain) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string pid = e.path().filename();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream f(e.path() / "cmdline");
    std::string raw((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    std::vector<std::string> args;
    std::stringstream ss(raw);
    for (std::string a; std::getline(ss, a, '\0');) args.push_back(a);
    for (std::size_t i = 0; i + 1 < args.size(); ++i)
      if (args[i] == "--domain" && args[i + 1] == std::to_string(domain) &&
          args[0].find("tsmpc") != std::string::npos) {
        std::string c;
        for (const auto& a : args) c += a + " ";
        found.push_back(pid + ": " + c);
        break;
      }
  }
  return found;
}

// Fast DDS files in /dev/shm modified since `since` that no live process holds open or mapped.
std::vector<std::string> orphan_shm_files(fs::file_time_type since) {
  std::set<std::string> held;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string pid = e.path().filename();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::error_code ec;
    for (const auto& fd : fs::directory_iterator(e.path() / "fd", ec)) {
      std::error_code ec2;
      const auto t = fs::read_symlink(fd.path(), ec2);
      if (!ec2) held.insert(t.string());
    }
    std::ifstream maps(e.path() / "maps");
    for (std::string line; std::getline(maps, line);) {
      const auto p = line.find("/dev/shm/");
      if (p != std::string::npos) held.insert(line.substr(p));
    }
  }
  std::vector<std::string> orphans;
  for (const auto& e : fs::directory_iterator("/dev/shm")) {
    const std::string n = e.path().filename();
    if (n.rfind("fastrtps_", 0) != 0 && n.rfind("fast_datasharing", 0) != 0) continue;
    std::error_code ec;
    const auto t = fs::last_write_time(e.path(), ec);
    if (ec || t < since) continue;
    if (!held.count(e.path().string()) && !held.count(e.path().string() + " (deleted)")) orphans.push_back(n);
  }
  return orphans;
}

class Swap : public tsmpc::test::SystemTest {
 protected:
  Swap() : SystemTest({.dir_prefix = "tsmpc-swap", .own_domain = false, .keep_dir_on_failure = true}) {}
  void SetUp() override {
    ::prctl(PR_SET_CHILD_SUBREAPER, 1);  // the worker tsmpcctl spawns becomes our child
    // UDP only, on loopback (the launcher test uses the default transports). With Fast DDS's SHM
    // transport and the CPU saturated, a worker joining a running loop was sometimes discovered
    // only after ~10 s and the loop then crawled at 20-25 steps/s until the end (every step
    // waiting for a reliable repair); with UDP only, never in the same runs (docs/operations.md,
    // "Known limits").
    ::setenv("FASTRTPS_DEFAULT_PROFILES_FILE", (kSrc + "/deploy/fastdds/udp-loopback.xml").c_str(), 1);
    // One deployment for the services, the launcher's and this test's observers (the observers
    // announce it too: admission.hpp, an observer of another deployment would not take the
    // blender's commands).
    ::setenv("TSMPC_DEPLOYMENT", "swap-test", 1);
    SystemTest::SetUp();
  }
  // The workers tsmpcctl started (adopted as their subreaper).
  void after_processes() override {
    for (pid_t pid : adopted_) {
      ::kill(pid, SIGTERM);
      int st = 0;
      for (int i = 0; i < 50 && ::waitpid(pid, &st, WNOHANG) == 0; ++i) std::this_thread::sleep_for(100ms);
      if (::kill(pid, 0) == 0) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &st, 0);
      }
    }
  }

  // The eight processes with fixed controller ids (oaN-primary), plus extra workers ({name, args...}).
  void start_system(int domain, const std::string& mode, double period, int steps,
                    const std::vector<std::vector<std::string>>& extra_workers = {},
                    const std::string& system = kSystem, bool failover = false) {
    auto c = tsmpc::test::run_args(domain, mode, period);
    if (failover) c.push_back("--failover");  // hot standby: every service (qos::Failover)
    // The run starts once the extra workers are matched too (their states from the plant, their
    // controls by the blender): otherwise a standby can answer alone for its region at first.
    const int extra = static_cast<int>(extra_workers.size());
    const auto plus_extra = [&](int n) { return std::to_string(n + extra); };
    for (auto s : tsmpc::test::deployment(system, db_, {"--steps", std::to_string(steps)})) {
      if (s.name == "blender") {
        for (const auto& w : extra_workers) start_service({w.front(), "tsmpc-mpc-worker", {w.begin() + 1, w.end()}}, c);
        if (extra) s.args.insert(s.args.end(), {"--expect-workers", plus_extra(tsmpc::test::deployment_of(system).loop_writers(tdds::topic::local_control))});
      }
      if (s.name == "plant" && extra)
        s.args.insert(s.args.end(), {"--expect-readers", plus_extra(tsmpc::test::deployment_of(system).loop_readers(tdds::topic::plant_state))});
      if (s.region) {
        s.name = "mpc-oa" + std::to_string(s.region);
        s.args.insert(s.args.end(), {"--controller-id", "oa" + std::to_string(s.region) + "-primary"});
      }
      start_service(s, c);
    }
  }
  // The recording's only run, which must have ended (complete), with its states and commands.
  struct Recorded {
    std::string run;
    std::vector<tsmpc::recording::PlantStateRow> st;
    std::vector<tsmpc::recording::CommandRow> cmd;
  };
  Recorded read_ended_run(const tsmpc::recording::RunReader& r) {
    Recorded out;
    out.run = only_run(r);
    auto info = r.find_run(out.run);
    EXPECT_TRUE(info && info->complete) << "run " << out.run << " did not end";
    out.st = r.plant_state(out.run);
    out.cmd = r.commands(out.run);
    return out;
  }

  std::vector<pid_t> adopted_;
};

// The step of the last blender controller_change of `region` to controller `to`, if any.
std::optional<int64_t> last_change_to(const tsmpc::recording::RunReader& r, const std::string& run, int region,
                                      const std::string& to) {
  std::optional<int64_t> step;
  for (const auto& e : r.events(run))
    if (e.kind == "controller_change" && e.source == "blender" && e.change && e.change->region == region &&
        e.change->to == to)
      step = e.step;
  return step;
}

// Waits (WaitSet) until a sample of `r` satisfies `pred`; false on timeout.
template <class T, class Pred>
bool wait_for_sample(tdds::Reader<T>& r, Pred pred, std::chrono::seconds timeout) {
  tdds::Waiter w;
  w.attach(r.condition());
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    w.wait(200ms);
    T sample;
    while (r.take(sample))
      if (pred(sample)) return true;
  }
  return false;
}

// Until a command with step >= `from` was seen.
bool wait_commands(tdds::Reader<msg::Command>& cr, uint32_t from, std::chrono::seconds timeout) {
  return wait_for_sample(cr, [&](const msg::Command& c) { return c.step() >= from; }, timeout);
}

// Waits for the plant's (durable) START event. An observer creates its loop readers only after
// it: the services' start-up conditions count matched readers, and an observer's command reader
// matched during start-up stood in for the recorder's, which then missed command 0.
bool wait_run_started(const tdds::ParticipantPtr& part, std::chrono::seconds timeout) {
  tdds::Reader<msg::RunEvent> er(part, tdds::qos::run_event_reader());
  return wait_for_sample(
      er, [](const msg::RunEvent& e) { return e.kind() == msg::RunEventKind::EVENT_START && e.source() == "plant"; },
      timeout);
}

}  // namespace

#ifdef TSMPC_LAUNCH_EXE
// (a) tsmpc-launch runs deploy/compose.yaml (env overrides for domain, db, mode) and SIGTERM
// brings every service down with no process or shared-memory file left.
TEST_F(Swap, LauncherStartsComposeServicesAndSigtermLeavesNothing) {
  const int domain = 90;
  const auto since = fs::file_time_type::clock::now() - 1s;
  ::setenv("TSMPC_DOMAIN", std::to_string(domain).c_str(), 1);
  ::setenv("TSMPC_DB", db_.c_str(), 1);
  ::setenv("TSMPC_MODE", "realtime", 1);
  ::setenv("TSMPC_PERIOD", "0.05", 1);  // 100 steps = 5 s: SIGTERM arrives mid-run
  ::setenv("TSMPC_SYSTEM", system_with_ts("0.05").c_str(), 1);
  ::setenv("TSMPC_PROFILES", "", 1);  // the default transports (this host only)
  procs_.push_back(std::make_unique<Process>(
      "launch",
      std::vector<std::string>{TSMPC_LAUNCH_EXE, "up", "-f", kSrc + "/deploy/compose.yaml", "--bin-dir", kBin,
                               "-p", "tsmpc-swap-test"},
      dir_ + "/launch.log"));
  for (const char* v : {"TSMPC_DOMAIN", "TSMPC_DB", "TSMPC_MODE", "TSMPC_PERIOD", "TSMPC_SYSTEM", "TSMPC_PROFILES"})
    ::unsetenv(v);
  {
    auto part = tdds::Participant::create(domain, "observer", {.trust = {.deployment = "swap-test"}});
    ASSERT_TRUE(wait_run_started(part, 60s)) << "the deployment never started a run";
    tdds::Reader<msg::Command> cr(part, tdds::qos::command_reader(tdds::Mode::realtime, 50ms, tdds::qos::RealtimeLoop{}));
    ASSERT_TRUE(wait_commands(cr, 5, 60s)) << "the deployment never commanded the plant";
    const auto running = processes_on_domain(domain);
    EXPECT_EQ(running.size(), 8u) << "the eight default services run";
  }  // the observer leaves before the shutdown
  proc("launch").signal(SIGTERM);
  auto rc = proc("launch").wait(60s);
  ASSERT_TRUE(rc.has_value()) << "the launcher did not stop";
  EXPECT_EQ(*rc, 0);
  const std::string out = tsmpc::test::read_file(dir_ + "/launch.log");
  for (const char* s : {"recorder", "estimator", "mpc-oa1", "mpc-oa2", "mpc-oa3", "mpc-oa4", "blender", "plant"})
    EXPECT_NE(out.find(std::string(s) + " "), std::string::npos) << s << " printed nothing";
  EXPECT_TRUE(processes_on_domain(domain).empty()) << processes_on_domain(domain).front();
  const auto orphans = orphan_shm_files(since);
  EXPECT_TRUE(orphans.empty()) << orphans.size() << " shared-memory files left, e.g. " << orphans.front();
}
#endif

// (b) Live swap in lockstep with tsmpcctl: exactly one local control per region and step, the old
// controller before s and the new one from s on, equal to the in-process loop that switches at s.
TEST_F(Swap, LockstepSwapWithTsmpcctlIsExactAndMatchesInProcessSwitch) {
  const int domain = 91, steps = 12000, region = 2;
  // The paper scenario with the reference switching every 10 s (100 steps), so that the loop
  // never settles and the controller swap changes the trajectory wherever it happens.
  const std::string system = dir_ + "/switching.yaml";
  {
    std::ifstream in(kSystem);
    std::ofstream out(system);
    for (std::string line; std::getline(in, line);) {
      if (line.find("- {t: 0.0, y_des:") != std::string::npos) {
        for (int i = 0; i * 100 < steps; ++i)
          out << "    - {t: " << i * 10.0 << ", y_des: " << (i % 2 ? "[-0.3, 0.2, -0.5]" : "[0.6, 0.5, 1.0]") << "}\n";
        continue;
      }
      out << line << "\n";
    }
  }
  const control::SystemConfig cfg = control::load_system_config(system);
  ASSERT_GT(cfg.scenario.references.size(), 100u);
  control::TuningSet tuned = cfg.tuning;
  tuned.method = "manual";
  for (auto& r : tuned.regions) r.lambda *= 4.0;  // a clearly different controller
  const std::string tuning_file = dir_ + "/oa2-heavy.yaml";
  control::write_tuning_file(tuning_file, tuned);

  start_system(domain, "lockstep", 0.0, steps, {}, system);
  {
    auto part = tdds::Participant::create(domain, "observer", {.trust = {.deployment = "swap-test"}});
    ASSERT_TRUE(wait_run_started(part, 90s)) << "the run did not start";
    tdds::Reader<msg::Command> cr(part, tdds::qos::command_reader(tdds::Mode::lockstep, {}, tdds::qos::RealtimeLoop{}));
    ASSERT_TRUE(wait_commands(cr, 10, 90s)) << "the run did not start";
  }
  // tsmpcctl without the deployment token, as from another shell: the worker it starts must join
  // the running plant's deployment by itself, or the blender would not obey it.
  procs_.push_back(std::make_unique<Process>(
      "tsmpcctl",
      std::vector<std::string>{"/usr/bin/env", "-u", "TSMPC_DEPLOYMENT", kBin + "/tsmpcctl", "swap", "--region",
                               std::to_string(region), "--tuning", tuning_file, "--domain", std::to_string(domain),
                               "--system", system, "--controller-id", "oa2-heavy", "--log", dir_ + "/oa2-heavy.log"},
      dir_ + "/tsmpcctl.log"));
  Process& ctl = *procs_.back();
  auto crc = ctl.wait(60s);
  ASSERT_TRUE(crc.has_value()) << "tsmpcctl swap did not return";
  const std::string out = tsmpc::test::read_file(ctl.log_file());
  std::smatch m;
  if (std::regex_search(out, m, std::regex("pid ([0-9]+)"))) adopted_.push_back(std::stoi(m[1]));
  ASSERT_EQ(*crc, 0) << out;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("-> oa2-heavy from step ([0-9]+)"))) << out;
  const int s = std::stoi(m[1]);
  ASSERT_GT(s, 0);
  ASSERT_LT(s, steps) << "the swap must happen during the run";
  expect_exit("mpc-oa2", 0, 30s);  // the old controller exits after its last step
  EXPECT_TRUE(proc("plant").running()) << "the old controller exits before the run ends";
  expect_exit("plant", 0, 180s);
  expect_exit("recorder", 0, 60s);
  for (pid_t pid : adopted_) {
    int st = 0;
    for (int i = 0; i < 300 && ::waitpid(pid, &st, WNOHANG) == 0; ++i) std::this_thread::sleep_for(100ms);
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "new worker exit status " << st;
  }
  adopted_.clear();

  tsmpc::recording::RunReader r(db_);
  const auto [run, st, cmd] = read_ended_run(r);
  const auto loc = r.local_control(run);  // ordered by step, region
  ASSERT_EQ(st.size(), static_cast<std::size_t>(steps));
  ASSERT_EQ(cmd.size(), static_cast<std::size_t>(steps));
  ASSERT_EQ(loc.size(), static_cast<std::size_t>(4 * steps)) << "exactly one local control per region and step";
  for (int k = 0; k < steps; ++k)
    for (int j = 0; j < 4; ++j) {
      const auto& l = loc[static_cast<std::size_t>(4 * k + j)];
      ASSERT_EQ(l.step, k);
      ASSERT_EQ(l.region, j + 1);
      const std::string want = (j + 1 == region && k >= s) ? "oa2-heavy" : "oa" + std::to_string(j + 1) + "-primary";
      ASSERT_EQ(l.controller_id, want) << "step " << k << " region " << j + 1;
    }
  for (const auto& c : cmd) ASSERT_EQ(c.regions_mask, 0x0F);
  int changes = 0;
  for (const auto& e : r.events(run))
    if (e.kind == "controller_change" && e.source == "blender" && e.change && e.change->region == 2 && e.step > 0) {
      ++changes;
      EXPECT_EQ(e.step, s);
      EXPECT_EQ(e.change->from, "oa2-primary");
      EXPECT_EQ(e.change->to, "oa2-heavy");
    }
  EXPECT_EQ(changes, 1) << "the recorder logs the change once, at step s";

  // The in-process loop switching region 2's tuning at the same step.
  control::ClosedLoopOptions opt;
  opt.steps = steps;
  control::TuningChange ch;
  ch.step = s;
  ch.tuning = tuned.regions[region - 1];
  opt.changes.push_back(ch);
  const auto ref = control::run_closed_loop(cfg, cfg.tuning, opt);
  ASSERT_EQ(ref.steps.size(), static_cast<std::size_t>(steps));
  const double tol = 1e-12;
  double worst = 0;
  for (int k = 0; k < steps; ++k) {
    const auto& rk = ref.steps[static_cast<std::size_t>(k)];
    for (int i = 0; i < 6; ++i) {
      worst = std::max(worst, std::abs(st[static_cast<std::size_t>(k)].x[static_cast<std::size_t>(i)] - rk.x[i]));
      ASSERT_NEAR(st[static_cast<std::size_t>(k)].x[static_cast<std::size_t>(i)], rk.x[i], tol) << "x" << i << " step " << k;
    }
    for (int i = 0; i < 3; ++i)
      ASSERT_NEAR(cmd[static_cast<std::size_t>(k)].u[static_cast<std::size_t>(i)], rk.blend.u[i], tol) << "u step " << k;
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 3; ++i)
        ASSERT_NEAR(loc[static_cast<std::size_t>(4 * k + j)].u[static_cast<std::size_t>(i)],
                    rk.local[static_cast<std::size_t>(j)].u[i], tol)
            << "local u region " << j + 1 << " step " << k;
  }
  // The swap changed the trajectory (otherwise the comparison would prove nothing).
  control::ClosedLoopOptions plain;
  plain.steps = steps;
  const auto unswapped = control::run_closed_loop(cfg, cfg.tuning, plain);
  double diff = 0;
  for (int k = s + 1; k < steps; ++k)
    for (int j = 0; j < 3; ++j)
      diff = std::max(diff, std::abs(unswapped.steps[static_cast<std::size_t>(k)].local[1].u[j] -
                                     ref.steps[static_cast<std::size_t>(k)].local[1].u[j]));
  EXPECT_GT(diff, 1e-6) << "the new tuning must change region 2's answers";
  std::cout << "swap at step " << s << " of " << steps << "; max |x - x_inprocess| = " << worst
            << "; region 2 local u differs from the unswapped loop by up to " << diff << "\n";
}

// (c) Hot standby in realtime: kill -9 the primary of region 2; the standby's samples arrive
// within 3 periods, commands keep coming every period, the recorder logs the change. At 50 ms:
// this host's worst wake-up lateness (cyclictest, SCHED_FIFO at 4 ms for 60 s: 19.8 ms) stays
// under one period, a third of the bound, so a host stall alone cannot break it; the 10 ms and
// faster figures are the benchmarks' (bench/capacity.sh, bench/ab.sh).
TEST_F(Swap, RealtimeFailoverToStandbyWithinThreePeriods) {
  const int domain = 92, steps = 250, kill_at = 100;
  const auto period = 50ms;
  const double period_s = std::chrono::duration<double>(period).count();
  const double period_ms = period_s * 1000.0;
  const std::string system = system_with_ts(std::to_string(period_s));
  start_system(domain, "realtime", period_s, steps,
               {{"mpc-oa2-standby", "--system", system, "--region", "2", "--controller-id", "oa2-standby",
                 "--strength", "5"}},
               system, /*failover=*/true);
  auto part = tdds::Participant::create(domain, "observer", {.trust = {.deployment = "swap-test"}});
  ASSERT_TRUE(wait_run_started(part, 60s)) << "the run did not start";
  tdds::Reader<msg::Command> cr(part, tdds::qos::command_reader(tdds::Mode::realtime, period, tdds::qos::RealtimeLoop{}));
  tdds::Reader<msg::LocalControl> lr(
      part, tdds::qos::local_control_reader(tdds::Mode::realtime, period, tdds::qos::RealtimeLoop{}, tdds::qos::Failover::on));
  tdds::Waiter w;
  w.attach(cr.condition());
  w.attach(lr.condition());
  std::optional<Clock::time_point> killed, standby_first;
  std::optional<uint32_t> kill_step;
  std::optional<Clock::time_point> last_cmd;
  Clock::duration max_gap{0};
  int standby_before_kill = 0;
  const auto until = Clock::now() + 90s;
  while (proc("plant").running() && Clock::now() < until) {
    w.wait(100ms);
    msg::Command c;
    while (cr.take(c)) {
      const auto now = Clock::now();
      // The takeover window: the 10 periods after the kill.
      if (killed && last_cmd && now - *killed < 10 * period) max_gap = std::max(max_gap, now - *last_cmd);
      last_cmd = now;
      if (!killed && c.step() >= kill_at) {
        proc("mpc-oa2").signal(SIGKILL);
        killed = Clock::now();
        kill_step = c.step();
      }
    }
    msg::LocalControl l;
    while (lr.take(l)) {
      if (l.region() != 2 || l.controller_id() != "oa2-standby") continue;
      if (!killed) ++standby_before_kill;
      else if (!standby_first) standby_first = Clock::now();
    }
    if (proc("plant").wait(0ms)) break;
  }
  ASSERT_TRUE(killed) << "the run never reached step " << kill_at;
  ASSERT_TRUE(standby_first) << "the standby never took over";
  const double takeover_ms = std::chrono::duration<double, std::milli>(*standby_first - *killed).count();
  const double gap_ms = std::chrono::duration<double, std::milli>(max_gap).count();
  std::cout << "takeover: standby's first sample " << takeover_ms << " ms after kill -9 (period " << period_ms << " ms); "
            << "largest gap between commands " << gap_ms << " ms\n";
  // The primary owns region 2 while alive; only a write later than the 2T lease/deadline (a
  // primary descheduled under load) lets a standby sample through.
  EXPECT_LE(standby_before_kill, 5) << "the primary owns region 2 while alive";
  EXPECT_LE(takeover_ms, 3.0 * period_ms) << "takeover within 3 periods";
  EXPECT_LT(gap_ms, 2.5 * period_ms) << "a command every period during the takeover";
  expect_exit("plant", 0, 60s);
  expect_exit("recorder", 0, 60s);
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  const auto cmds = r.commands(run);
  std::set<int64_t> cmd_steps;
  for (const auto& c : cmds) cmd_steps.insert(c.step);
  for (int64_t k = *kill_step; k < *kill_step + 10; ++k) EXPECT_TRUE(cmd_steps.count(k)) << "no command for step " << k;
  int plant_misses = 0;
  for (const auto& e : r.events(run))
    if (e.kind == "deadline_miss" && e.source == "plant" && e.step >= static_cast<int64_t>(*kill_step) &&
        e.step < static_cast<int64_t>(*kill_step) + 10)
      ++plant_misses;
  // The plant never goes without a command: every step above has one, and the observer saw one
  // at least every 2.5 periods. At most one of these 10 ticks may apply the newest command held
  // from the step before (u(k) arriving after the tick): every participant processes the dead
  // writer at the same moment, which on 2 cores can cost one period (docs/operations.md).
  EXPECT_LE(plant_misses, 1) << "the plant held a command more than once during the takeover";
  const std::optional<int64_t> change_step = last_change_to(r, run, 2, "oa2-standby");
  ASSERT_TRUE(change_step) << "the recorder logs the change";
  EXPECT_GE(*change_step, static_cast<int64_t>(*kill_step));
  EXPECT_LE(*change_step, static_cast<int64_t>(*kill_step) + 5);
  // From the change on, region 2's recorded controls are the standby's.
  for (const auto& l : r.local_control(run))
    if (l.region == 2 && l.step > *change_step) {
      ASSERT_EQ(l.controller_id, "oa2-standby") << "step " << l.step;
    }
}

// (c') Hot standby in lockstep: kill -9 region 2's primary mid-run. No step may be skipped: the
// loop pauses (liveliness lease), the blender asks the standby to answer the waiting step again,
// and the run ends equal to the in-process loop (the standby has the same tuning) to 1e-12.
TEST_F(Swap, LockstepFailoverToStandbySkipsNoStep) {
  const int domain = 93, steps = 3000, kill_at = 500;
  start_system(domain, "lockstep", 0.0, steps,
               {{"mpc-oa2-standby", "--system", kSystem, "--region", "2", "--controller-id", "oa2-standby",
                 "--strength", "5"}},
               kSystem, /*failover=*/true);
  {
    auto part = tdds::Participant::create(domain, "observer", {.trust = {.deployment = "swap-test"}});
    ASSERT_TRUE(wait_run_started(part, 90s)) << "the run did not start";
    tdds::Reader<msg::Command> cr(part, tdds::qos::command_reader(tdds::Mode::lockstep, {}, tdds::qos::RealtimeLoop{}));
    ASSERT_TRUE(wait_commands(cr, kill_at, 120s)) << "the run never reached step " << kill_at;
  }
  proc("mpc-oa2").signal(SIGKILL);
  ASSERT_TRUE(proc("mpc-oa2").wait(10s).has_value());
  expect_exit("plant", 0, 180s);
  expect_exit("recorder", 0, 60s);
  expect_exit("mpc-oa2-standby", 0, 30s);

  tsmpc::recording::RunReader r(db_);
  const auto [run, st, cmd] = read_ended_run(r);
  ASSERT_EQ(st.size(), static_cast<std::size_t>(steps)) << "every step ran";
  ASSERT_EQ(cmd.size(), static_cast<std::size_t>(steps)) << "every step was commanded";
  for (int k = 0; k < steps; ++k) {
    ASSERT_EQ(cmd[static_cast<std::size_t>(k)].step, k);
    ASSERT_EQ(cmd[static_cast<std::size_t>(k)].regions_mask, 0x0F) << "step " << k << " blended every region";
    ASSERT_FALSE(cmd[static_cast<std::size_t>(k)].degraded) << "step " << k;
  }
  const std::optional<int64_t> change_step = last_change_to(r, run, 2, "oa2-standby");
  ASSERT_TRUE(change_step) << "the recorder logs the change";
  EXPECT_GE(*change_step, kill_at);
  std::map<int64_t, std::vector<std::string>> region2;  // step -> the controllers of its rows
  for (const auto& l : r.local_control(run))
    if (l.region == 2) {
      region2[l.step].push_back(l.controller_id);
      if (l.step > *change_step) {
        ASSERT_EQ(l.controller_id, "oa2-standby") << "step " << l.step;
      }
    }
  std::string odd;  // the steps without exactly one row, named
  for (int k = 0; k < steps; ++k) {
    const auto it = region2.find(k);
    if (it == region2.end()) odd += " " + std::to_string(k) + ": none;";
    else if (it->second.size() != 1) {
      odd += " " + std::to_string(k) + ":";
      for (const auto& id : it->second) odd += " " + id;
      odd += ";";
    }
  }
  EXPECT_EQ(region2.size(), static_cast<std::size_t>(steps)) << "region 2 answered every step;" << odd;
  // The blender asked for the answer again only once the recorder had released the dead owner
  // (its writer_lost event), so the recorder took the standby's answer too.
  int released = 0;
  for (const auto& e : r.events(run)) released += e.kind == "writer_lost" && e.source == "recorder";
  EXPECT_GE(released, 1) << "the recorder reports the release of the killed primary's writer";
  const auto verdict = r.events(run);
  EXPECT_TRUE(std::any_of(verdict.begin(), verdict.end(), [](const auto& e) { return e.kind == "recording_complete"; }))
      << "the recorder's own verdict: every (step, region) held";
  // The same trajectory as the in-process loop: nothing was lost, repeated or reordered.
  const control::SystemConfig cfg = control::load_system_config(kSystem);
  control::ClosedLoopOptions opt;
  opt.steps = steps;
  const auto ref = control::run_closed_loop(cfg, cfg.tuning, opt);
  double worst = 0;
  for (int k = 0; k < steps; ++k) {
    for (int i = 0; i < 6; ++i)
      worst = std::max(worst, std::abs(st[static_cast<std::size_t>(k)].x[static_cast<std::size_t>(i)] -
                                       ref.steps[static_cast<std::size_t>(k)].x[i]));
    for (int i = 0; i < 3; ++i)
      ASSERT_NEAR(cmd[static_cast<std::size_t>(k)].u[static_cast<std::size_t>(i)],
                  ref.steps[static_cast<std::size_t>(k)].blend.u[i], 1e-12)
          << "u step " << k;
  }
  EXPECT_LE(worst, 1e-12);
  std::cout << "lockstep failover: killed at step >= " << kill_at << ", standby used from step " << *change_step
            << "; max |x - x_inprocess| = " << worst << "\n";
}

// (d) deploy/Dockerfile and deploy/compose.yaml: syntax, and consistency with the launcher.
// A tuning derived for another configuration (here another Ts) is refused before any worker
// starts or anything is discovered, naming the field and both values (docs/tuning.md).
TEST_F(Swap, SwapRefusesATuningOfAnotherConfigurationBeforeItStartsAWorker) {
  const control::SystemConfig cfg = control::load_system_config(kSystem);
  const std::string tuning_file = dir_ + "/foreign.yaml";
  YAML::Node extra;
  extra["inputs"]["Ts"] = 0.05;
  control::write_tuning_file(tuning_file, cfg.tuning, extra);
  Process ctl("tsmpcctl",
              {kBin + "/tsmpcctl", "swap", "--region", "2", "--tuning", tuning_file, "--domain", "94", "--system",
               kSystem},
              dir_ + "/tsmpcctl.log");
  const auto rc = ctl.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 2);
  const std::string log = tsmpc::test::read_file(dir_ + "/tsmpcctl.log");
  EXPECT_NE(log.find(tuning_file + ": inputs.Ts: derived for 0.05 s, the configuration has 0.1 s"), std::string::npos)
      << log;
  EXPECT_EQ(log.find("started"), std::string::npos) << "no worker started: " << log;
}

TEST_F(Swap, DockerfileAndComposeAreConsistentWithTheLauncher) {
  // Dockerfile: instructions (continuations joined), base image, dependency script, build, install.
  std::ifstream df(kSrc + "/deploy/Dockerfile");
  ASSERT_TRUE(df) << "deploy/Dockerfile missing";
  std::vector<std::pair<std::string, std::string>> ins;
  std::string line, cur;
  while (std::getline(df, line)) {
    if (cur.empty() && (line.empty() || line[0] == '#')) continue;
    const bool cont = !line.empty() && line.back() == '\\';
    cur += cont ? line.substr(0, line.size() - 1) + " " : line;
    if (cont) continue;
    std::istringstream is(cur);
    std::string kw;
    is >> kw;
    std::string rest;
    std::getline(is, rest);
    ins.emplace_back(kw, rest);
    cur.clear();
  }
  ASSERT_TRUE(cur.empty()) << "dangling line continuation";
  const std::set<std::string> known{"FROM", "RUN", "CMD", "LABEL", "EXPOSE", "ENV", "ADD", "COPY", "ENTRYPOINT",
                                    "VOLUME", "USER", "WORKDIR", "ARG", "ONBUILD", "STOPSIGNAL", "HEALTHCHECK", "SHELL"};
  ASSERT_FALSE(ins.empty());
  EXPECT_EQ(ins.front().first, "FROM");
  std::string all_run, workdir, last_stage;
  bool deps_copied = false, deploy_copied = false;
  std::set<std::string> stages;
  for (const auto& [kw, rest] : ins) {
    EXPECT_TRUE(known.count(kw)) << "unknown Dockerfile instruction " << kw;
    if (kw == "FROM") {  // FROM IMAGE [AS NAME]: Debian 12, or a stage built on it
      std::istringstream is(rest);
      std::string image, as, name;
      is >> image >> as >> name;
      EXPECT_TRUE(image == "debian:12" || image == "debian:bookworm" || stages.count(image))
          << "stage " << name << " is not built on Debian 12: FROM " << rest;
      if (!name.empty()) stages.insert(name);
      last_stage = name;
    }
    if (kw == "RUN") all_run += rest + "\n";
    if (kw == "WORKDIR") workdir = rest;
    if (kw == "COPY" && rest.find("scripts/install-deps.sh") != std::string::npos) deps_copied = true;
    if (kw == "COPY" && rest.find("deploy/ /opt/tsmpc/deploy") != std::string::npos) deploy_copied = true;
  }
  EXPECT_EQ(last_stage, "runtime") << "a build without --target gives the from-source runtime image";
  EXPECT_TRUE(stages.count("runtime-prebuilt")) << "the target for programs built on the host";
  EXPECT_TRUE(deps_copied && all_run.find("install-deps.sh") != std::string::npos) << "the project's install-deps.sh";
  EXPECT_NE(all_run.find("cmake --build"), std::string::npos);
  EXPECT_NE(workdir.find("/opt/tsmpc"), std::string::npos);
  EXPECT_TRUE(deploy_copied);
  // The programs the image carries: scripts/stage-programs.sh's list, which the build stage runs.
  ASSERT_NE(all_run.find("scripts/stage-programs.sh"), std::string::npos) << all_run;
  std::set<std::string> image_programs;
  {
    const std::string sp = tsmpc::test::read_file(kSrc + "/scripts/stage-programs.sh");
    const auto from = sp.find("programs=(");
    ASSERT_NE(from, std::string::npos) << "no programs=( list in scripts/stage-programs.sh";
    std::istringstream words(sp.substr(from + 10, sp.find(')', from) - from - 10));
    for (std::string w; words >> w;) image_programs.insert(w);
  }

#ifdef TSMPC_LAUNCH_EXE
  // Compose: parsed by the launcher's own parser with every profile; the same services, each
  // with a container set-up and a command whose binary is built here and installed by the image.
  namespace launch = tsmpc::launch;
  launch::LoadOptions lo;
  lo.profiles = {"*"};
  lo.env = {};
  lo.read_dotenv = false;
  lo.regions_of = [](const std::string& s) { return tsmpc::test::deployment_of(kSrc + "/" + s).regions(); };
  const launch::Project p = launch::load_compose_file(kSrc + "/deploy/compose.yaml", lo);
  for (const auto& wmsg : p.warnings)
    EXPECT_EQ(wmsg.find("not implemented"), std::string::npos) << "launcher warning: " << wmsg;
  std::set<std::string> names;
  for (const auto& s : p.services) names.insert(s.name);
  const std::set<std::string> expected{"recorder", "estimator", "mpc-oa1", "mpc-oa2", "mpc-oa3", "mpc-oa4", "blender",
                                       "plant", "mpc-oa1-standby", "mpc-oa2-standby", "mpc-oa3-standby",
                                       "mpc-oa4-standby", "bridge"};
  EXPECT_EQ(names, expected);
  std::set<std::string> ids;
  for (const auto& s : p.services) {
    const auto argv = s.argv();
    ASSERT_FALSE(argv.empty()) << s.name;
    const std::string exe = argv.front();
    EXPECT_TRUE(fs::exists(kBin + "/" + exe)) << s.name << ": " << exe << " is not built";
    EXPECT_TRUE(image_programs.count(exe)) << s.name << ": the image does not install " << exe;
    for (std::size_t i = 0; i + 1 < argv.size(); ++i) {
      if (argv[i] == "--system" || argv[i] == "--config") {
        EXPECT_TRUE(fs::exists(kSrc + "/" + argv[i + 1])) << s.name << ": " << argv[i + 1] << " not in deploy/";
      }
      if (argv[i] == "--controller-id") {
        EXPECT_TRUE(ids.insert(argv[i + 1]).second) << "duplicate id " << argv[i + 1];
      }
    }
    const bool standby = s.name.find("standby") != std::string::npos;
    EXPECT_EQ(standby, std::find(s.profiles.begin(), s.profiles.end(), "standby") != s.profiles.end()) << s.name;
  }
  EXPECT_EQ(ids.size(), 8u) << "every worker has its own controller id";
  // Container keys docker compose needs (the launcher reports them as container-only infos).
  std::string infos;
  for (const auto& i : p.infos) infos += i + "\n";
  for (const char* k : {"image", "build", "network_mode", "ipc"})
    EXPECT_NE(infos.find(std::string("'") + k + "'"), std::string::npos) << "compose lacks " << k << "\n" << infos;
  // The launcher itself accepts the file with every profile (from the root: it reads TSMPC_SYSTEM's model).
  Process cfgp("config", {TSMPC_LAUNCH_EXE, "config", "-f", kSrc + "/deploy/compose.yaml", "--profile", "*"},
               dir_ + "/config.log", kSrc);
  auto rc = cfgp.wait(30s);
  ASSERT_TRUE(rc);
  EXPECT_EQ(*rc, 0) << tsmpc::test::read_file(dir_ + "/config.log");
#endif
}
