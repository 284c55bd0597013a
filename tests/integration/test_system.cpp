// End-to-end tests of the distributed system: the real processes over real DDS, a unique domain
// per test, synchronised on process exits and DDS events (WaitSets), never on sleeps.
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>

#include "process.hpp"
#include "recording/run_db.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using tsmpc::test::Process;
namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;

namespace {

const std::string kBin = TSMPC_BIN_DIR;
const std::string kSystem = std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml";

class System : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    name_ = std::string(info->test_suite_name()) + "." + info->name();
    domain_ = tsmpc::test::domain_for(name_);
    char tmpl[] = "/tmp/tsmpc-it-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    db_ = dir_ + "/runs.db";
  }
  void TearDown() override {
    for (auto& p : procs_) p->terminate();
    if (HasFailure())
      for (auto& p : procs_) std::cerr << "---- " << p->name() << " ----\n" << tsmpc::test::read_file(p->log_file());
    procs_.clear();
    tsmpc::test::clean_shm(domain_);
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  Process& start(const std::string& name, std::vector<std::string> args) {
    args.insert(args.begin(), kBin + "/tsmpc-" + (name.rfind("mpc-worker", 0) == 0 ? "mpc-worker" : name));
    procs_.push_back(std::make_unique<Process>(name, args, dir_ + "/" + name + ".log"));
    return *procs_.back();
  }
  Process& proc(const std::string& name) {
    for (auto& p : procs_)
      if (p->name() == name) return *p;
    throw std::runtime_error("no process " + name);
  }
  std::vector<std::string> common(const std::string& mode, double period) const {
    return {"--domain", std::to_string(domain_), "--mode", mode, "--period", std::to_string(period),
            "--startup-timeout", "60"};
  }
  // The eight processes. plant_extra: e.g. --steps, --wait-for.
  void start_system(const std::string& mode = "lockstep", double period = 0.0,
                    std::vector<std::string> plant_extra = {}) {
    auto c = common(mode, period);
    auto with = [&](std::vector<std::string> a) {
      a.insert(a.end(), c.begin(), c.end());
      return a;
    };
    start("recorder", with({"--db", db_}));
    start("estimator", with({"--system", system_}));
    for (int r = 1; r <= 4; ++r) start("mpc-worker-" + std::to_string(r), with({"--system", system_, "--region", std::to_string(r)}));
    start("blender", with({"--system", system_}));
    auto pa = with({"--system", system_});
    pa.insert(pa.end(), plant_extra.begin(), plant_extra.end());
    start("plant", pa);
  }
  void expect_clean_exit(const std::string& name, std::chrono::milliseconds timeout = 90s) {
    auto rc = proc(name).wait(timeout);
    ASSERT_TRUE(rc.has_value()) << name << " did not exit";
    EXPECT_EQ(*rc, 0) << name << " exit code";
  }
  std::string only_run(const tsmpc::recording::RunReader& r) {
    auto runs = r.runs();
    EXPECT_EQ(runs.size(), 1u);
    return runs.empty() ? std::string() : runs.front().run_id;
  }

  // The default scenario with another Ts (realtime needs --period == Ts): written to the test dir.
  std::string system_with_ts(const std::string& ts) { return tsmpc::test::system_with_ts(kSystem, ts, dir_); }

  std::string system_ = kSystem;
  std::string name_, dir_, db_;
  int domain_ = 0;
  std::vector<std::unique_ptr<Process>> procs_;
};

// tsmpc-sim CSV: header -> column.
std::map<std::string, std::vector<std::string>> read_csv(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);
  std::vector<std::string> names;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) names.push_back(c);
  std::map<std::string, std::vector<std::string>> cols;
  while (std::getline(f, line)) {
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string c; std::getline(ls, c, ',') && i < names.size(); ++i) cols[names[i]].push_back(c);
  }
  return cols;
}

void check_complete(const tsmpc::recording::RunReader& r, const std::string& run, std::size_t steps) {
  auto info = r.find_run(run);
  ASSERT_TRUE(info);
  EXPECT_TRUE(info->complete);
  EXPECT_EQ(info->mode, "lockstep");
  const auto st = r.plant_state(run);
  ASSERT_EQ(st.size(), steps);
  for (std::size_t k = 0; k < steps; ++k) EXPECT_EQ(st[k].step, static_cast<int64_t>(k));
  EXPECT_EQ(r.membership(run).size(), steps);
  EXPECT_EQ(r.local_control(run).size(), 4 * steps);
  const auto cmds = r.commands(run);
  ASSERT_EQ(cmds.size(), steps);
  for (const auto& c : cmds) {
    EXPECT_EQ(c.regions_mask, 0x0F);
    EXPECT_FALSE(c.degraded);
  }
  EXPECT_EQ(r.controller_configs(run).size(), 4u);
  int starts = 0, stops = 0;
  for (const auto& e : r.events(run)) {
    starts += e.kind == "start";
    stops += e.kind == "stop";
  }
  EXPECT_EQ(starts, 1);
  EXPECT_EQ(stops, 1);
}

}  // namespace

TEST_F(System, LockstepEndToEndRecordsEveryStepAndTracks) {
  start_system();
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  for (const char* n : {"estimator", "mpc-worker-1", "mpc-worker-2", "mpc-worker-3", "mpc-worker-4", "blender"})
    expect_clean_exit(n, 10s);
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, 100);
  // Tracking: the in-process loop settles to ~1e-13 on this scenario; require 1e-6 at the end.
  const auto st = r.plant_state(run);
  const auto& last = st.back();
  EXPECT_NEAR(last.x[0], last.ydes[0], 1e-6);
  EXPECT_NEAR(last.x[2], last.ydes[1], 1e-6);
  EXPECT_NEAR(last.x[4], last.ydes[2], 1e-6);
}

TEST_F(System, LockstepEqualsInProcessLoopSampleForSample) {
  const std::string csv = dir_ + "/sim.csv";
  Process sim("sim", {kBin + "/tsmpc-sim", "--config", kSystem, "--out", csv, "--quiet"}, dir_ + "/sim.log");
  auto src = sim.wait(60s);
  ASSERT_TRUE(src);
  ASSERT_EQ(*src, 0);
  start_system();
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, 100);

  auto cols = read_csv(csv);
  ASSERT_EQ(cols["step"].size(), 100u);
  auto val = [&](const std::string& c, std::size_t k) { return std::stod(cols.at(c).at(k)); };
  const double tol = 1e-12;
  const auto st = r.plant_state(run);
  const auto mem = r.membership(run);
  const auto cmd = r.commands(run);
  const auto loc = r.local_control(run);  // ordered by step, region
  const char* xs[] = {"phi", "phi_dot", "theta", "theta_dot", "psi", "psi_dot"};
  for (std::size_t k = 0; k < 100; ++k) {
    for (int i = 0; i < 6; ++i) ASSERT_NEAR(st[k].x[i], val(xs[i], k), tol) << "x" << i << " step " << k;
    for (int j = 0; j < 4; ++j) ASSERT_NEAR(mem[k].mu[j], val("mu" + std::to_string(j + 1), k), tol) << "mu step " << k;
    for (int i = 0; i < 3; ++i) ASSERT_NEAR(cmd[k].u[i], val("u" + std::to_string(i + 1), k), tol) << "u step " << k;
    for (int j = 0; j < 4; ++j) {
      const auto& l = loc[4 * k + j];
      ASSERT_EQ(l.step, static_cast<int64_t>(k));
      ASSERT_EQ(l.region, j + 1);
      for (int i = 0; i < 3; ++i)
        ASSERT_NEAR(l.u[i], val("oa" + std::to_string(j + 1) + "_u" + std::to_string(i + 1), k), tol)
            << "local u region " << j + 1 << " step " << k;
    }
  }
}

TEST_F(System, BadMessagesAreRefusedAndRecorded) {
  // An injector joins the run: the plant also waits for its ready event.
  start_system("lockstep", 0.0,
               {"--wait-for", "estimator,mpc-worker-1,mpc-worker-2,mpc-worker-3,mpc-worker-4,blender,recorder,injector"});
  {
    auto part = tdds::Participant::create(domain_, "injector");
    const auto mode = tdds::Mode::lockstep;
    tdds::Reader<msg::RunInfo> info_r(part, tdds::qos::run_info_reader());
    tdds::Writer<msg::PlantState> sw(part, tdds::qos::plant_state_writer(mode, {}));
    tdds::Writer<msg::LocalControl> lw(part, tdds::qos::local_control_writer(mode, {}, 1));
    tdds::Writer<msg::RunEvent> ew(part, tdds::qos::run_event_writer());
    std::string run_id;
    {
      tdds::Waiter w;
      w.attach(info_r.condition());
      w.attach(sw.condition(eprosima::fastdds::dds::StatusMask::publication_matched()));
      w.attach(lw.condition(eprosima::fastdds::dds::StatusMask::publication_matched()));
      const auto until = std::chrono::steady_clock::now() + 60s;
      while (run_id.empty() || sw.matched() < 7 || lw.matched() < 2) {
        msg::RunInfo ri;
        while (info_r.take(ri)) run_id = ri.run_id().to_string();
        if (run_id.size() && sw.matched() >= 7 && lw.matched() >= 2) break;
        ASSERT_LT(std::chrono::steady_clock::now(), until) << "services not up";
        w.wait(until - std::chrono::steady_clock::now());
      }
    }
    msg::PlantState bad;
    bad.run_id(run_id);
    bad.step(0);
    bad.x({NAN, 0, 0, 0, 0, 0});
    ASSERT_TRUE(sw.write(bad));
    msg::LocalControl lc;
    lc.region(7);
    lc.run_id(run_id);
    lc.step(0);
    lc.controller_id("injector");
    ASSERT_TRUE(lw.write(lc));
    msg::RunEvent ready;
    ready.run_id(run_id);
    ready.kind(msg::RunEventKind::EVENT_READY);
    ready.source("injector");
    ready.text("bad samples written");
    ASSERT_TRUE(ew.write(ready));
    sw.wait_acked(5000ms);
    lw.wait_acked(5000ms);
    ew.wait_acked(5000ms);
    expect_clean_exit("plant");
    expect_clean_exit("recorder");
  }
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, 100);  // never acted on: the run is exactly a clean one
  std::map<std::string, int> nan_refusals, region_refusals;
  for (const auto& e : r.events(run)) {
    if (e.kind != "refused_message") continue;
    if (e.text.find("non-finite x") != std::string::npos) ++nan_refusals[e.source];
    if (e.text.find("region 7 out of range") != std::string::npos) ++region_refusals[e.source];
  }
  for (const char* s : {"estimator", "mpc-worker-1", "mpc-worker-2", "mpc-worker-3", "mpc-worker-4", "blender", "recorder"})
    EXPECT_EQ(nan_refusals[s], 1) << s << " did not refuse the NaN state";
  EXPECT_EQ(region_refusals["blender"], 1);
  EXPECT_EQ(region_refusals["recorder"], 1);
}

TEST_F(System, RealtimeWithStoppedWorkerDegradesAndKeepsCommanding) {
  const int steps = 400;  // 4 s at 10 ms
  system_ = system_with_ts("0.01");  // realtime: the period is the scenario's Ts
  start_system("realtime", 0.01, {"--steps", std::to_string(steps)});
  auto part = tdds::Participant::create(domain_, "observer");
  tdds::Reader<msg::Command> cr(part, tdds::qos::command_reader(tdds::Mode::realtime, std::chrono::milliseconds(10)));
  tdds::Waiter w;
  w.attach(cr.condition());
  std::optional<uint32_t> stopped_at;
  uint32_t resumed_at = 0;
  int degraded_seen = 0, without_region2 = 0;
  const auto until = std::chrono::steady_clock::now() + 60s;
  while (proc("plant").running() && std::chrono::steady_clock::now() < until) {
    w.wait(200ms);
    msg::Command c;
    while (cr.take(c)) {
      if (!stopped_at && c.step() >= 50) {
        proc("mpc-worker-2").signal(SIGSTOP);
        stopped_at = c.step();
      }
      if (stopped_at && !resumed_at && c.step() > *stopped_at + 5) {
        degraded_seen += c.degraded();
        without_region2 += (c.regions_mask() & 0x2) == 0;
      }
      if (stopped_at && !resumed_at && c.step() >= *stopped_at + 150) {
        proc("mpc-worker-2").signal(SIGCONT);
        resumed_at = c.step();
      }
    }
    if (proc("plant").wait(0ms)) break;
  }
  ASSERT_TRUE(stopped_at);
  EXPECT_GT(degraded_seen, 100);
  EXPECT_GT(without_region2, 100);
  expect_clean_exit("plant", 30s);
  expect_clean_exit("recorder", 30s);
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  const auto cmds = r.commands(run);
  EXPECT_GT(cmds.size(), static_cast<std::size_t>(steps * 9 / 10)) << "the plant must keep receiving commands";
  int degraded = 0;
  for (const auto& c : cmds) degraded += c.degraded;
  EXPECT_GT(degraded, 100);
  int blender_misses = 0, plant_misses_events = 0;
  std::string stop_text;
  for (const auto& e : r.events(run)) {
    if (e.kind == "deadline_miss" && e.source == "blender") ++blender_misses;
    if (e.kind == "deadline_miss" && e.source == "plant") ++plant_misses_events;
    if (e.kind == "stop" && e.source == "plant") stop_text = e.text;
  }
  EXPECT_EQ(blender_misses, degraded) << "every degraded command is recorded as a deadline miss";
  // Every command the plant missed is counted in its stop summary and recorded as an event.
  const auto pos = stop_text.find("\"missed_commands\":");
  ASSERT_NE(pos, std::string::npos) << stop_text;
  EXPECT_EQ(std::stoi(stop_text.substr(pos + 18)), plant_misses_events);
}

// The blender paused for far more than its 64-step window (and its 32-deep histories): when it
// resumes, every state it gets is beyond the window. It must drop the stale steps (counted,
// late_sample event) and follow the newest state, not refuse everything for the rest of the run.
TEST_F(System, RealtimeBlenderPausedBeyondItsWindowFollowsTheNewestState) {
  const int steps = 500;  // 5 s at 10 ms
  system_ = system_with_ts("0.01");
  // A participant lease longer than the pause: the blender stays matched (no rediscovery after
  // the pause; that is another test's subject), so only the window logic is exercised.
  auto rt = common("realtime", 0.01);
  rt.insert(rt.end(), {"--participant-lease-ms", "10000"});
  auto with = [&](std::vector<std::string> a) {
    a.insert(a.end(), rt.begin(), rt.end());
    return a;
  };
  start("recorder", with({"--db", db_}));
  start("estimator", with({"--system", system_}));
  for (int r = 1; r <= 4; ++r) start("mpc-worker-" + std::to_string(r), with({"--system", system_, "--region", std::to_string(r)}));
  start("blender", with({"--system", system_}));
  start("plant", with({"--system", system_, "--steps", std::to_string(steps)}));
  auto part = tdds::Participant::create(domain_, "observer");
  tdds::Reader<msg::Command> cr(part, tdds::qos::command_reader(tdds::Mode::realtime, std::chrono::milliseconds(10)));
  tdds::Waiter w;
  w.attach(cr.condition());
  std::optional<uint32_t> stopped_at;
  std::optional<std::chrono::steady_clock::time_point> stop_time;
  bool resumed = false;
  uint32_t max_after = 0;
  const auto until = std::chrono::steady_clock::now() + 60s;
  while (proc("plant").running() && std::chrono::steady_clock::now() < until) {
    w.wait(50ms);
    msg::Command c;
    while (cr.take(c)) {
      if (!stopped_at && c.step() >= 50) {
        proc("blender").signal(SIGSTOP);
        stopped_at = c.step();
        stop_time = std::chrono::steady_clock::now();
      }
      if (resumed) max_after = std::max(max_after, c.step());
    }
    if (stop_time && !resumed && std::chrono::steady_clock::now() - *stop_time > 1500ms) {  // ~150 periods
      proc("blender").signal(SIGCONT);
      resumed = true;
    }
    if (proc("plant").wait(0ms)) break;
  }
  ASSERT_TRUE(stopped_at);
  ASSERT_TRUE(resumed);
  EXPECT_GT(max_after, *stopped_at + 150) << "the blender must command again after the pause";
  expect_clean_exit("plant", 30s);
  expect_clean_exit("recorder", 30s);
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  int dropped_events = 0;
  for (const auto& e : r.events(run))
    if (e.kind == "late_sample" && e.source == "blender" && e.text.find("dropped") != std::string::npos) ++dropped_events;
  EXPECT_GE(dropped_events, 1) << "the stale steps are recorded";
  const auto cmds = r.commands(run);
  ASSERT_FALSE(cmds.empty());
  EXPECT_GT(cmds.back().step, static_cast<std::int64_t>(steps - 50)) << "commands until the end of the run";
}

TEST_F(System, RealtimePeriodOtherThanTsIsRefused) {
  // The controllers are discretised at the scenario's Ts: a realtime period that differs is a
  // model mismatch, refused with exit 2 and a message naming both and the way out.
  auto args = common("realtime", 0.001);
  args.insert(args.begin(), {"--system", kSystem, "--wait-for", "", "--expect-readers", "0"});
  auto& p = start("plant", args);
  auto rc = p.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 2);
  const std::string log = tsmpc::test::read_file(p.log_file());
  EXPECT_NE(log.find("differs from the scenario's Ts"), std::string::npos) << log;
  EXPECT_NE(log.find("paper-step-1ms.yaml"), std::string::npos) << log;
}

TEST_F(System, ParticipantIdWhosePortsDoNotExistIsRefused) {
  // Domain 232 leaves room for ids up to 62 (ports <= 65535): 63 is a usage error naming the
  // option, the domain and the bound, before any DDS entity exists.
  auto& p = start("estimator", {"--system", kSystem, "--domain", "232", "--participant-id", "63"});
  auto rc = p.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 2);
  const std::string log = tsmpc::test::read_file(p.log_file());
  EXPECT_NE(log.find("--participant-id"), std::string::npos) << log;
  EXPECT_NE(log.find("domain 232 (at most 62)"), std::string::npos) << log;
}
