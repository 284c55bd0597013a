// End-to-end tests of the distributed system: the real processes over real DDS, a unique domain
// per test, synchronised on process exits and DDS events (WaitSets), never on sleeps.
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>

#include "deploy/deployment.hpp"
#include "system_fixture.hpp"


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
  std::string run;
  expect_system_equals_sim(1e-12, run);
}

// A model of other sizes than the quad-tilt-wing's (tests/models/duffing2.yaml: 2 states, 1 input,
// 1 output, 2 premises, 4 vertices) through the whole distributed loop, the recording included:
// it equals the in-process loop bit for bit.
TEST_F(System, LockstepOfAnotherModelEqualsInProcessLoopBitForBit) {
  system_ = tsmpc::test::kSrc + "/tests/models/duffing2-step.yaml";
  std::string run;
  expect_system_equals_sim(0.0, run);
}

// A model of 16 vertices (tests/models/duffing-pair.yaml, 4 premises) launched as the deployment is.
TEST_F(System, SixteenWorkersFromTheComposeFileEqualTheInProcessLoopBitForBit) {
  expect_launch_equals_sim(tsmpc::test::kSrc + "/tests/models/duffing-pair-step.yaml", 60, 16);
}

// The quadruple tank at its non-minimum-phase point (deploy/config/quadtank-nonmin-phase.yaml:
// 4 premises, 16 vertices, 400 steps of 5 s, the model's parameters changed by the system file)
// launched as the deployment is: the recording equals the in-process loop bit for bit.
TEST_F(System, QuadrupleTankSixteenWorkersEqualTheInProcessLoopBitForBit) {
  expect_launch_equals_sim(tsmpc::test::kSrc + "/deploy/config/quadtank-nonmin-phase.yaml", 400, 16);
}

namespace {
// The text of `file` with each `edits` pair (from, to) replaced once, written into `dir`.
std::string edited_system(const std::string& dir, const std::string& file,
                          const std::vector<std::pair<std::string, std::string>>& edits, const std::string& extra = {}) {
  std::ifstream f(file);
  std::stringstream ss;
  ss << f.rdbuf();
  std::string text = ss.str();
  for (const auto& [from, to] : edits) {
    const auto at = text.find(from);
    if (at == std::string::npos) throw std::runtime_error(file + ": no '" + from + "' to replace");
    text.replace(at, from.size(), to);
  }
  const std::string path = dir + "/system.yaml";
  std::ofstream(path) << text << extra;
  return path;
}
const std::string kPerturbed = tsmpc::test::kSrc + "/deploy/config/paper-step-perturbed.yaml";
}  // namespace

// Every perturbation at once, gusts and noise included: the plant service's seeded generators give
// the in-process loop's numbers bit for bit (tsmpc-sim's CSV has 17 digits, so tolerance 0 is exact).
TEST_F(System, LockstepPerturbedPlantEqualsInProcessLoopBitForBit) {
  // The shipped perturbed scenario with the delay line and a bias too.
  system_ = edited_system(dir_, kPerturbed, {{"delay_steps: 0", "delay_steps: 1"}, {"bias: [0, 0", "bias: [0.001, 0"}});
  std::string run;
  expect_system_equals_sim(0.0, run);
  tsmpc::recording::RunReader r(db_);
  // The loop ran on measurements: the recorded state is not the true one.
  const auto st = r.plant_state(run);
  EXPECT_NE(st[50].x, st[50].x_true);
  EXPECT_NE(st[50].disturbance, std::vector<double>(3));
}

// Integral action across the distributed loop: +-30 % inertia error and a torque step inside the
// input margins, and every output returns to its reference.
TEST_F(System, LockstepTracksWithoutOffsetUnderMismatchAndATorqueStep) {
  system_ = edited_system(dir_, kSystem, {{"  steps: 100", "  steps: 250"}}, R"(
plant:
  scale: {Ixx: 0.7, Iyy: 1.3, Izz: 0.7}
disturbances:
  - {kind: step, t: 3.05, torque: [0.008, -0.006, 0.003]}
)");
  start_system();
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, 250);
  double worst = 0, kick = 0;
  for (const auto& s : r.plant_state(run))
    for (int i = 0; i < 3; ++i) {
      const double e = std::abs(s.x_true[2 * i] - s.ydes[i]);
      if (s.t >= 15.0) worst = std::max(worst, e);
      if (s.t > 3.05 && s.t < 6.0) kick = std::max(kick, e);
    }
  EXPECT_GT(kick, 1e-3);  // the step did push the outputs away
  EXPECT_LT(worst, 1e-6);
}

TEST_F(System, BadMessagesAreRefusedAndRecorded) {
  // An injector joins the run: the plant also waits for its ready event.
  start_system("lockstep", 0.0,
               {"--wait-for", "estimator,mpc-worker-1,mpc-worker-2,mpc-worker-3,mpc-worker-4,blender,recorder,injector"});
  {
    // Invalid samples from writers the system admits (admission.hpp): one participant announces
    // itself as a plant, one as a worker, so the services' validation is what refuses them.
    tdds::qos::ParticipantSettings extra;
    extra.participant_id = tdds::qos::extra_participant_id();
    auto part = tdds::Participant::create(domain_, "tsmpc-plant", extra);
    extra.participant_id = tdds::qos::extra_participant_id();
    auto worker_part = tdds::Participant::create(domain_, "tsmpc-mpc-worker-1", extra);
    // Its READY from a participant announcing "injector": a READY counts only from the
    // participant of the service it names (dds/run_events.hpp).
    extra.participant_id = tdds::qos::extra_participant_id();
    auto injector_part = tdds::Participant::create(domain_, "injector", extra);
    const auto mode = tdds::Mode::lockstep;
    tdds::Reader<msg::RunInfo> info_r(part, tdds::qos::run_info_reader());
    tdds::Writer<msg::PlantState> sw(part, tdds::qos::plant_state_writer(mode, {}, tdds::qos::RealtimeLoop{}));
    tdds::Writer<msg::LocalControl> lw(worker_part, tdds::qos::local_control_writer(mode, {}, tdds::qos::RealtimeLoop{}, 1));
    tdds::Writer<msg::RunEvent> ew(injector_part, tdds::qos::run_event_writer());
    std::string run_id;
    {
      tdds::Waiter w;
      w.attach(info_r.condition());
      w.attach(sw.condition(eprosima::fastdds::dds::StatusMask::publication_matched()));
      w.attach(lw.condition(eprosima::fastdds::dds::StatusMask::publication_matched()));
      const auto until = std::chrono::steady_clock::now() + 60s;
      // State readers: estimator, the 4 workers, the recorder (the blender reads none).
      while (run_id.empty() || sw.matched() < 6 || lw.matched() < 2) {
        msg::RunInfo ri;
        while (info_r.take(ri)) run_id = ri.run_id().to_string();
        if (run_id.size() && sw.matched() >= 6 && lw.matched() >= 2) break;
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
    // Every reader holds the bad samples before the run starts (READY below): a reader bound to
    // the real plant would otherwise refuse a late one as an intrusion, not as invalid.
    ASSERT_TRUE(sw.wait_acked(5000ms));
    ASSERT_TRUE(lw.wait_acked(5000ms));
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
  for (const char* s : {"estimator", "mpc-worker-1", "mpc-worker-2", "mpc-worker-3", "mpc-worker-4", "recorder"})
    EXPECT_EQ(nan_refusals[s], 1) << s << " did not refuse the NaN state";
  EXPECT_EQ(nan_refusals.count("blender"), 0u) << "the blender reads no plant state";
  EXPECT_EQ(region_refusals["blender"], 1);
  EXPECT_EQ(region_refusals["recorder"], 1);
}

// Period 0.1 s and the blender's deadline at 0.2 of it: a degraded command then has 80 ms to
// reach the plant within its period, four times this host's worst wake-up lateness (19.8 ms,
// docs/operations.md "Failures"); at 10 ms (a 4 ms margin) a stalled host alone made it late.
TEST_F(System, RealtimeWithStoppedWorkerDegradesAndKeepsCommanding) {
  const int steps = 200;  // 20 s at 0.1 s: region 2 stopped for 120 of them
  system_ = system_with_ts("0.1");  // realtime: the period is the scenario's Ts
  start_system("realtime", 0.1, {"--steps", std::to_string(steps)}, {{"blender", {"--deadline", "0.2"}}});
  auto part = tdds::Participant::create(domain_, "observer");
  tdds::Reader<msg::Command> cr(
      part, tdds::qos::command_reader(tdds::Mode::realtime, std::chrono::milliseconds(100), tdds::qos::RealtimeLoop{}));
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
      if (!stopped_at && c.step() >= 20) {
        proc("mpc-worker-2").signal(SIGSTOP);
        stopped_at = c.step();
      }
      if (stopped_at && !resumed_at && c.step() > *stopped_at + 5) {
        degraded_seen += c.degraded();
        without_region2 += (c.regions_mask() & 0x2) == 0;
      }
      if (stopped_at && !resumed_at && c.step() >= *stopped_at + 120) {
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
  // The degraded commands are blended at the blender's deadline (0.2 of the period after the
  // step's first sample), within their period: a blender that waited for the next step instead
  // would make the plant miss every one of them.
  EXPECT_LT(plant_misses_events, degraded / 2) << "degraded commands must come within their period";
}

// The blender paused for far more than its 64-step window (and its 32-deep histories). When it
// resumes it gets what its shared-memory port kept of the backlog, in order, then the newest
// samples: each step is closed as soon as a newer one opens (the samples of a closed step are
// late), and a sample beyond the window moves it (the steps left behind are dropped). Which of
// the two happens depends on how much of the backlog the port kept; either way the pause is
// recorded (late_sample events) and the blender follows the newest step, rather than refusing
// everything for the rest of the run.
TEST_F(System, RealtimeBlenderPausedBeyondItsWindowFollowsTheNewestStep) {
  const int steps = 500;  // 5 s at 10 ms
  system_ = system_with_ts("0.01");
  // A participant lease longer than the pause: the blender stays matched (no rediscovery after
  // the pause; that is another test's subject), so only the window logic is exercised.
  auto rt = common("realtime", 0.01);
  rt.insert(rt.end(), {"--participant-lease-ms", "10000"});
  // Reliable loop readers: the paused blender is then handed the samples of the pause when it
  // resumes, which is what its window must sort out (best-effort readers, the realtime default,
  // drop most of them before it sees them).
  rt.insert(rt.end(), {"--loop-reliability", "reliable"});
  auto with = [&](std::vector<std::string> a) {
    a.insert(a.end(), rt.begin(), rt.end());
    return a;
  };
  start("recorder", with({"--system", system_, "--db", db_}));
  start("estimator", with({"--system", system_}));
  for (int r = 1; r <= 4; ++r) start("mpc-worker-" + std::to_string(r), with({"--system", system_, "--region", std::to_string(r)}));
  start("blender", with({"--system", system_}));
  start("plant", with({"--system", system_, "--steps", std::to_string(steps)}));
  auto part = tdds::Participant::create(domain_, "observer");
  tdds::Reader<msg::Command> cr(
      part, tdds::qos::command_reader(tdds::Mode::realtime, std::chrono::milliseconds(10), tdds::qos::RealtimeLoop{}));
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
      if (!stopped_at && c.step() >= 20) {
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
  int late_events = 0;
  for (const auto& e : r.events(run))
    if (e.kind == "late_sample" && e.source == "blender") ++late_events;
  EXPECT_GE(late_events, 1) << "the pause's late samples or dropped steps are recorded";
  const auto cmds = r.commands(run);
  ASSERT_FALSE(cmds.empty());
  EXPECT_GT(cmds.back().step, static_cast<std::int64_t>(steps - 50)) << "commands until the end of the run";
}

TEST_F(System, PlantThatGivesUpAtStartUpEndsTheRunItAnnounced) {
  // The plant waits for a service that never comes and gives up after its start-up timeout
  // (exit 3): the run it announced ends at 0 steps, and the recorder closes that run with the
  // fault that ended it, in or still before its own start-up wait. The plant's 10 s are the
  // time the recorder has to discover it (well under 1 s on one host).
  auto c = common("lockstep", 0.0);
  for (auto& s : tsmpc::test::deployment(system_, db_)) {
    auto extra = c;
    if (s.name == "plant") {
      const auto t = std::find(extra.begin(), extra.end(), "--startup-timeout");
      ASSERT_NE(t, extra.end());
      *(t + 1) = "10";
      extra.insert(extra.end(),
                   {"--wait-for", tsmpc::deploy::join(tsmpc::test::deployment_of(system_).ready_wait_list("plant")) + ",ghost"});
    }
    start_service(s, extra);
  }
  expect_exit("plant", 3, 90s);
  expect_clean_exit("recorder", 90s);
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  ASSERT_FALSE(run.empty());
  EXPECT_TRUE(r.incomplete_runs().empty()) << "the recorder ended the run (end_run)";
  EXPECT_TRUE(r.plant_state(run).empty());
  bool fault = false, stop = false;
  for (const auto& e : r.events(run)) {
    if (e.source != "plant") continue;
    fault |= e.kind == "fault" && e.text.find("not ready: ghost") != std::string::npos;
    stop |= e.kind == "stop" && e.step == 0;
  }
  EXPECT_TRUE(fault) << "the plant's start-up fault is recorded, naming who was not ready";
  EXPECT_TRUE(stop) << "the stop at 0 steps is recorded";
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

// A mistake in the system file is bad input, which no restart mends: every service that reads it
// exits 2 at once, naming the file and the key (as tsmpc-sim does).
TEST_F(System, ServicesExitTwoOnABadSystemFileNamingTheKey) {
  std::string system = tsmpc::test::read_file(kSystem);
  const auto at = system.find("  steps: ");
  ASSERT_NE(at, std::string::npos);
  system.replace(at, 9, "  stpes: ");
  const std::string bad = dir_ + "/bad.yaml";
  std::ofstream(bad) << system;
  for (const std::vector<std::string>& svc : {std::vector<std::string>{"plant"}, {"estimator"}, {"blender"},
                                              {"mpc-worker-2", "--region", "2"}}) {
    std::vector<std::string> args{"--system", bad, "--domain", std::to_string(domain_)};
    args.insert(args.end(), svc.begin() + 1, svc.end());
    auto& p = start(svc[0], args);
    const auto rc = p.wait(30s);
    ASSERT_TRUE(rc.has_value()) << svc[0];
    EXPECT_EQ(*rc, 2) << svc[0];
    const std::string log = tsmpc::test::read_file(p.log_file());
    EXPECT_NE(log.find(bad + ": scenario.stpes: unknown key"), std::string::npos) << svc[0] << ": " << log;
  }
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

// The deployment runs one worker per vertex of its model: a worker asked for a region the model
// does not have (here duffing2.yaml without its damper premise: 2 vertices, region 3) is refused
// at start, naming the option, the model and its vertices.
TEST_F(System, WorkerOfARegionTheModelDoesNotHaveIsRefusedByName) {
  std::string model = tsmpc::test::read_file(tsmpc::test::kSrc + "/tests/models/duffing2.yaml");
  std::string system = tsmpc::test::read_file(tsmpc::test::kSrc + "/tests/models/duffing2-step.yaml");
  const auto cut = [](std::string& text, const std::string& what, const std::string& with) {
    const auto at = text.find(what);
    ASSERT_NE(at, std::string::npos) << what;
    text.replace(at, what.size(), with);
  };
  cut(model, "name: duffing2", "name: duffing1");
  cut(model, "  - {name: z2, expr: \"w^2\", min: 0, max: 4}\n", "");
  cut(model, "-(c + c3*z2)/m", "-c/m");
  cut(model, " - c3*w^3", "");
  cut(system, "    - {region: 3, nc: 4, np: 20, lambda: [0.3]}\n    - {region: 4, nc: 4, np: 20, lambda: [0.4]}\n", "");
  std::ofstream(dir_ + "/duffing2.yaml") << model;
  std::ofstream(dir_ + "/system.yaml") << system;
  auto& p = start("mpc-worker-3",
                  {"--system", dir_ + "/system.yaml", "--region", "3", "--domain", std::to_string(domain_)});
  auto rc = p.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_NE(*rc, 0);
  const std::string log = tsmpc::test::read_file(p.log_file());
  EXPECT_NE(log.find("--region 3: the model 'duffing1' of " + dir_ + "/system.yaml has 2 vertices (regions 1..2)"),
            std::string::npos)
      << log;
}
