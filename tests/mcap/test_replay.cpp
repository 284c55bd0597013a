// tsmpc-replay: the pace plan and its statistics against hand computations; a replay received
// by DDS readers of the replay's deployment (in order, the recorded values, its own run id);
// a replay looping next to a live deployment on the same domain, which records its run exactly
// as the in-process loop computes it, and whose recording (with the recorder's times) exports
// to an MCAP file the independent reader decodes into its rows.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <random>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>

#include "analysis/analysis.hpp"
#include "control/closed_loop.hpp"
#include "control/config.hpp"
#include "mcap/export.hpp"
#include "proc/exit_code.hpp"
#include "mcap/replay.hpp"
#include "mcap_checks.hpp"
#include "recording_checks.hpp"
#include "system_test.hpp"

namespace fs = std::filesystem;
namespace ctl = tsmpc::control;
namespace rec = tsmpc::recording;
namespace mc = tsmpc::mcap;
namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;
using namespace std::chrono_literals;

namespace {

const std::string kConfig = std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml";
const std::string kReplay = std::string(TSMPC_BIN_DIR) + "/tsmpc-replay";

// The default scenario's in-process run (lambda as given) recorded as run `id` into `db`.
void record_in_process(const fs::path& db, const std::string& id, double lambda) {
  auto cfg = ctl::load_system_config(kConfig);
  for (auto& t : cfg.tuning.regions) t.lambda.setConstant(lambda);
  const auto result = ctl::run_closed_loop(cfg, cfg.tuning);
  rec::RunWriter w(db);
  tsmpc::analysis::RecordOptions o;
  o.started_at = "2026-12-21T01:00:00.000Z";
  tsmpc::analysis::record_closed_loop(result, cfg, w, id, tsmpc::analysis::default_controller_ids(cfg.tuning), o);
}

mc::TimedSample at(std::int64_t ns, mc::Sample s) {
  mc::TimedSample t;
  t.log_ns = t.publish_ns = ns;
  t.sample = std::move(s);
  return t;
}

}  // namespace

// Samples at 0, 1, 2, 3 s and a controller configuration at 0.5 s: from 1.5 s at rate 2 the
// configuration comes first (due 0), then the samples at 2 and 3 s, due at 0.25 and 0.75 s.
TEST(ReplayPlan, DueTimesAreRecordedTimesOverRateFromTheStart) {
  mc::RunSamples run;
  run.info_ns = 1000000000;
  for (int k = 0; k < 4; ++k) {
    msg::PlantState s;
    s.step(static_cast<std::uint32_t>(k));
    run.samples.push_back(at(run.info_ns + k * 1000000000LL, s));
  }
  run.samples.insert(run.samples.begin() + 1, at(run.info_ns + 500000000, msg::ControllerConfig{}));
  const auto p = mc::plan_replay(run, 2.0, 1.5);
  EXPECT_EQ(p.order, (std::vector<std::size_t>{1, 3, 4}));
  EXPECT_EQ(p.due_ns, (std::vector<std::int64_t>{0, 250000000, 750000000}));
  EXPECT_EQ(p.from_ns, 1500000000);
  // The configuration stands for the pass's start; the samples for their own times.
  EXPECT_EQ(p.at_ns, (std::vector<std::int64_t>{2500000000, 3000000000, 4000000000}));
  const auto all = mc::plan_replay(run, 0.5, 0.0);  // half speed: twice the recorded offsets
  EXPECT_EQ(all.due_ns, (std::vector<std::int64_t>{0, 1000000000, 2000000000, 4000000000, 6000000000}));

  for (double bad : {0.0, -1.0, double(NAN), double(INFINITY)}) {
    try {
      mc::plan_replay(run, bad, 0.0);
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("--rate"), std::string::npos) << e.what();
    }
  }
  for (double bad : {-0.5, 3.5, double(NAN)}) {
    try {
      mc::plan_replay(run, 1.0, bad);
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("--from"), std::string::npos) << e.what();
    }
  }
}

// A lockstep run recorded in 30 ms (steps 0..3, Ts 0.5 s) with a configuration received after
// step 1 and an event of step 1 received after step 2: at the steps' pace each sample stands for
// its step times Ts, the configuration and the late event at the newest step before them, so the
// recorded order is kept.
TEST(ReplayPlan, StepsPaceIsTheStepTimesTsInTheRecordedOrder) {
  mc::RunSamples run;
  run.info_ns = 1000000000;
  run.ts = 0.5;
  const auto state = [](std::uint32_t k) {
    msg::PlantState s;
    s.step(k);
    return s;
  };
  msg::RunEvent late;
  late.step(1);
  run.samples = {at(run.info_ns, state(0)), at(run.info_ns + 10000000, state(1)),
                 at(run.info_ns + 12000000, msg::ControllerConfig{}), at(run.info_ns + 20000000, state(2)),
                 at(run.info_ns + 21000000, late), at(run.info_ns + 30000000, state(3))};
  const auto p = mc::plan_replay(run, 1.0, 0.0, mc::Pace::steps);
  EXPECT_EQ(p.order, (std::vector<std::size_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(p.due_ns, (std::vector<std::int64_t>{0, 500000000, 500000000, 1000000000, 1000000000, 1500000000}));
  const auto from = mc::plan_replay(run, 2.0, 0.75, mc::Pace::steps);  // from 0.75 s at twice the pace
  EXPECT_EQ(from.order, (std::vector<std::size_t>{2, 3, 4, 5})) << "the configuration before it first";
  EXPECT_EQ(from.due_ns, (std::vector<std::int64_t>{0, 125000000, 125000000, 375000000}));
  const auto recorded = mc::plan_replay(run, 1.0, 0.0, mc::Pace::recorded);
  EXPECT_EQ(recorded.due_ns.back(), 30000000);
  run.ts = 0;
  EXPECT_THROW(mc::plan_replay(run, 1.0, 0.0, mc::Pace::steps), std::invalid_argument);
}

TEST(ReplayPlan, PaceStatsByHand) {
  // 2 s recorded published over 1.002 s; lateness 1, 2, 3 ms.
  const auto st = mc::pace_stats({0, 1000000000, 2000000000}, {0, 500000000, 1000000000},
                                 {1000000, 502000000, 1003000000});
  EXPECT_EQ(st.samples, 3u);
  EXPECT_DOUBLE_EQ(st.recorded_s, 2.0);
  EXPECT_DOUBLE_EQ(st.wall_s, 1.002);
  EXPECT_DOUBLE_EQ(st.achieved_rate, 2.0 / 1.002);
  EXPECT_DOUBLE_EQ(st.lateness_median_ms, 2.0);  // nearest rank: the 2nd of 3
  EXPECT_DOUBLE_EQ(st.lateness_p99_ms, 3.0);     // ceil(2.97) = 3rd
  EXPECT_DOUBLE_EQ(st.lateness_max_ms, 3.0);
  EXPECT_THROW(mc::pace_stats({0}, {0, 1}, {0}), std::invalid_argument);
}

class Replay : public tsmpc::test::SystemTest {};

// The replay of an in-process run at 20 times its pace, received by readers of the replay's
// deployment: every state, membership, local control and command of the run in step order with
// the recorded values, under run id "<run>-replay-1", and its RunInfo in mode "replay".
TEST_F(Replay, SamplesArriveInOrderWithTheRecordedValues) {
  const fs::path db = dir_ + "/src.db";
  record_in_process(db, "orig", 1.0);
  const std::string token = "replay-test-" + std::to_string(::getpid());
  auto part = tdds::Participant::create(domain_, "tsmpc-replay-test",
                                        {.lease = 2000ms, .announcement = 400ms,
                                         .participant_id = tdds::qos::extra_participant_id(),
                                         .trust = {.deployment = token}});
  const tdds::Period period = 5ms;
  const tdds::qos::RealtimeLoop loop{};  // the services' default, as the replay's writers
  const auto rq = [](eprosima::fastdds::dds::DataReaderQos q) { return tdds::qos::recorder_reader(std::move(q)); };
  tdds::Reader<msg::PlantState> states(part, rq(tdds::qos::plant_state_reader(tdds::Mode::realtime, period, loop)));
  tdds::Reader<msg::Membership> mems(part, rq(tdds::qos::membership_reader(tdds::Mode::realtime, period, loop)));
  tdds::Reader<msg::LocalControl> locals(part, rq(tdds::qos::local_control_reader(tdds::Mode::realtime, period, loop)));
  tdds::Reader<msg::Command> cmds(part, rq(tdds::qos::command_reader(tdds::Mode::realtime, period, loop)));
  tdds::Reader<msg::RunInfo> infos(part, tdds::qos::run_info_reader());
  tdds::Reader<msg::RunEvent> events(part, rq(tdds::qos::run_event_reader()));

  auto& p = spawn("replay", {kReplay, db.string(), "--domain", std::to_string(domain_), "--deployment", token,
                             "--rate", "20", "--wait-readers", "1", "--startup-timeout", "60"});
  const auto rc = p.wait(120s);
  ASSERT_TRUE(rc.has_value()) << "replay did not exit";
  ASSERT_EQ(*rc, 0) << tsmpc::test::read_file(p.log_file());
  const auto log = tsmpc::test::read_file(p.log_file());
  EXPECT_NE(log.find("achieved rate"), std::string::npos) << log;
  std::cout << log;

  rec::RunReader r(db);
  // The replay waited for our acks (wait_acked) before it exited: everything is in the histories.
  msg::RunInfo info;
  ASSERT_TRUE(infos.take(info));
  EXPECT_EQ(info.run_id(), "orig-replay-1");
  EXPECT_EQ(info.mode(), "replay");
  EXPECT_EQ(info.config_json(), r.find_run("orig")->config_json);

  const auto want_states = r.plant_state("orig");
  std::size_t k = 0;
  for (msg::PlantState s; states.take(s); ++k) {
    ASSERT_LT(k, want_states.size());
    const auto& w = want_states[k];
    EXPECT_EQ(s.run_id(), "orig-replay-1");
    ASSERT_EQ(s.step(), w.step) << "out of order";
    EXPECT_TRUE(tsmpc::test::same_bits(s.x(), w.x) && tsmpc::test::same_bits(s.u_prev(), w.u_prev) &&
                tsmpc::test::same_bits(s.y_des(), w.ydes) && tsmpc::test::same_bits(s.x_true(), w.x_true) &&
                tsmpc::test::same_bits(s.disturbance(), w.disturbance) && tsmpc::test::same_bits(s.t(), w.t))
        << "step " << w.step;
  }
  EXPECT_EQ(k, want_states.size());
  EXPECT_EQ(k, 100u);

  const auto want_mems = r.membership("orig");
  k = 0;
  for (msg::Membership m; mems.take(m); ++k) {
    ASSERT_LT(k, want_mems.size());
    ASSERT_EQ(m.step(), want_mems[k].step) << "out of order";
    EXPECT_TRUE(tsmpc::test::same_bits(m.mu(), want_mems[k].mu)) << "step " << m.step();
  }
  EXPECT_EQ(k, want_mems.size());

  const auto want_cmds = r.commands("orig");
  k = 0;
  for (msg::Command c; cmds.take(c); ++k) {
    ASSERT_LT(k, want_cmds.size());
    ASSERT_EQ(c.step(), want_cmds[k].step) << "out of order";
    EXPECT_TRUE(tsmpc::test::same_bits(c.u(), want_cmds[k].u)) << "step " << c.step();
    EXPECT_EQ(c.regions_mask(), want_cmds[k].regions_mask);
  }
  EXPECT_EQ(k, want_cmds.size());

  // Local controls: per region (one instance each) in step order.
  std::map<int, std::vector<msg::LocalControl>> by_region;
  for (msg::LocalControl l; locals.take(l);) by_region[l.region()].push_back(l);
  std::map<int, std::vector<rec::LocalControlRow>> want_locals;
  for (const auto& l : r.local_control("orig")) want_locals[l.region].push_back(l);
  ASSERT_EQ(by_region.size(), 4u);
  for (auto& [region, got] : by_region) {
    const auto& want = want_locals[region];
    ASSERT_EQ(got.size(), want.size()) << "region " << region;
    for (std::size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i].step(), want[i].step) << "region " << region << " out of order";
      EXPECT_TRUE(tsmpc::test::same_bits(got[i].u(), want[i].u) && tsmpc::test::same_bits(got[i].du(), want[i].du));
      EXPECT_EQ(got[i].controller_id(), want[i].controller_id);
    }
  }
  std::size_t n_events = 0;
  for (msg::RunEvent e; events.take(e);) n_events += e.run_id() == "orig-replay-1";
  EXPECT_EQ(n_events, r.events("orig").size());
}

// A replay (of another run: lambda = 0.1) looping on the domain of a live lockstep deployment
// while it runs: the live services never act on it, the recorder records neither its RunInfo nor
// its configurations, and the live run is exactly the in-process loop's. Its recording, with the
// recorder's receive and source times, exports to MCAP and decodes into its rows.
TEST_F(Replay, LiveDeploymentBesideALoopingReplayIsUndisturbedAndExports) {
  const fs::path src = dir_ + "/src.db", ref = dir_ + "/ref.db";
  record_in_process(src, "other", 0.1);
  record_in_process(ref, "ref", 1.0);
  auto& replay = spawn("replay", {kReplay, src.string(), "--domain", std::to_string(domain_), "--rate", "5", "--loop"});
  const auto c = tsmpc::test::run_args(domain_, "lockstep", 0.0);
  for (const auto& s : tsmpc::test::deployment(tsmpc::test::kSystem, db_)) start_service(s, c);
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  for (const char* n : {"estimator", "mpc-worker-1", "mpc-worker-2", "mpc-worker-3", "mpc-worker-4", "blender"})
    expect_clean_exit(n, 10s);
  ASSERT_TRUE(replay.running()) << tsmpc::test::read_file(replay.log_file());
  replay.signal(SIGTERM);
  const auto rc = replay.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0) << tsmpc::test::read_file(replay.log_file());
  const auto log = tsmpc::test::read_file(replay.log_file());
  std::cout << log;
  EXPECT_NE(log.find("pass 1 (other-replay-1)"), std::string::npos) << log;

  rec::RunReader live(db_);
  const std::string run = only_run(live);
  EXPECT_EQ(run.find("replay"), std::string::npos) << run;
  tsmpc::test::check_complete(live, run, 100);
  rec::RunReader in_process(ref);
  const auto a = live.plant_state(run), b = in_process.plant_state("ref");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k)
    ASSERT_TRUE(tsmpc::test::same_bits(a[k].x, b[k].x) && tsmpc::test::same_bits(a[k].u_prev, b[k].u_prev))
        << "step " << k;
  const auto ca = live.commands(run), cb = in_process.commands("ref");
  ASSERT_EQ(ca.size(), cb.size());
  for (std::size_t k = 0; k < ca.size(); ++k) ASSERT_TRUE(tsmpc::test::same_bits(ca[k].u, cb[k].u)) << "step " << k;
  int intrusions = 0;
  for (const auto& e : live.events(run)) intrusions += e.kind == "intrusion";
  std::cout << "intrusion events recorded in the live run: " << intrusions << "\n";

  // The recorder's times: every loop row has them; receive after source, on one host's clock.
  for (const auto& s : a) {
    ASSERT_TRUE(s.times.has_value()) << "step " << s.step;
    EXPECT_GE(s.times->recv_ns, s.times->src_ns) << "step " << s.step;
  }
  for (const auto& l : live.local_control(run)) ASSERT_TRUE(l.times.has_value());
  std::vector<std::int64_t> transit;
  for (const auto& s : a) transit.push_back(s.times->recv_ns - s.times->src_ns);
  std::sort(transit.begin(), transit.end());
  std::cout << "plant state, source to reception: median " << transit[transit.size() / 2] * 1e-3 << " us, max "
            << transit.back() * 1e-3 << " us\n";
  const fs::path out = dir_ + "/live.mcap";
  const auto st = mc::export_mcap(live, {}, out);
  EXPECT_TRUE(st.left_out.size() <= 1) << st.left_out.front();  // the recorder's verdict event
  EXPECT_EQ(st.recorded_times, a.size() + live.membership(run).size() + live.local_control(run).size() +
                                   ca.size() + live.events(run).size() - st.left_out.size());
  const auto file = tsmpc::test::read_with_node(out);
  ASSERT_TRUE(file.contains("messages"));
  tsmpc::test::expect_well_formed(file);
  EXPECT_EQ(tsmpc::test::expect_run_equals(file, live, run, 0), file.at("messages").size());
}

// tsmpcctl status on a domain where only a replay runs: its run, as a replay.
TEST_F(Replay, TsmpcctlStatusShowsTheReplay) {
  const fs::path db = dir_ + "/src.db";
  record_in_process(db, "orig", 1.0);
  auto& replay = spawn("replay", {kReplay, db.string(), "--domain", std::to_string(domain_), "--loop"});
  tsmpc::proc::Options o;
  o.argv = {std::string(TSMPC_BIN_DIR) + "/tsmpcctl", "status", "--domain", std::to_string(domain_)};
  o.out = tsmpc::proc::Stream::pipe();
  o.err = tsmpc::proc::Stream::to_stdout();
  const auto r = tsmpc::proc::run(o, std::chrono::seconds(60));
  EXPECT_EQ(r.exit.code(), 0) << r.out;
  EXPECT_NE(r.out.find("run orig-replay-1  mode replay"), std::string::npos) << r.out;
  replay.signal(SIGTERM);
  const auto rc = replay.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0) << tsmpc::test::read_file(replay.log_file());
}

// What the replay refuses before it publishes anything, each with its exit code and the input named:
// a missing database (bad_input), a database without runs and an unknown run (no_data).
TEST_F(Replay, InputsWithNothingToReplayAreRefusedWithTheirCodes) {
  using tsmpc::ExitCode;
  const auto replay = [&](std::vector<std::string> args) {
    tsmpc::proc::Options o;
    o.argv = {kReplay};
    o.argv.insert(o.argv.end(), args.begin(), args.end());
    o.out = tsmpc::proc::Stream::pipe();
    o.err = tsmpc::proc::Stream::to_stdout();
    return tsmpc::proc::run(o, std::chrono::seconds(60));
  };
  const std::string domain = std::to_string(domain_);
  auto r = replay({dir_ + "/missing.db", "--domain", domain});
  EXPECT_EQ(r.exit.code(), to_int(ExitCode::bad_input)) << r.out;
  EXPECT_NE(r.out.find("missing.db"), std::string::npos) << r.out;

  const fs::path empty = dir_ + "/empty.db";
  { tsmpc::recording::RunWriter w(empty); }
  r = replay({empty.string(), "--domain", domain});
  EXPECT_EQ(r.exit.code(), to_int(ExitCode::no_data)) << r.out;
  EXPECT_NE(r.out.find("no runs recorded"), std::string::npos) << r.out;

  const fs::path db = dir_ + "/src.db";
  record_in_process(db, "orig", 1.0);
  r = replay({db.string(), "--run", "r9", "--domain", domain});
  EXPECT_EQ(r.exit.code(), to_int(ExitCode::no_data)) << r.out;
  EXPECT_NE(r.out.find("no run 'r9' (runs: orig)"), std::string::npos) << r.out;
}
