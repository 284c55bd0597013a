// The recorder's start-up, its rows and its lines (loop/recorder.hpp) with a fake clock: what the
// start-up waits for, what is stored of the samples, configurations and events taken, and what is
// refused.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "fakes.hpp"
#include "loop/recorder.hpp"

namespace tsmpc::loop {
namespace {

using namespace std::chrono_literals;
using test::FakeClock;
using test::RecordingReporter;
using test::kQtwSizes;
using test::qtw_model;
using test::zero_command;
using test::zero_local;
using test::zero_membership;
using test::zero_state;

msg::RunInfo run_info(const char* id, const char* mode = "lockstep") {
  msg::RunInfo ri;
  ri.run_id(id);
  ri.mode(mode);
  ri.scenario("paper step");
  ri.steps(100);
  ri.started_at("2024-05-01T12:00:00.000Z");
  ri.config_json("{}");
  return ri;
}

msg::ControllerConfig config(int region, const char* run_id = "") {
  msg::ControllerConfig cc;
  cc.region(static_cast<uint8_t>(region));
  cc.controller_id("oa" + std::to_string(region));
  cc.run_id(run_id);
  cc.method(msg::Method::METHOD_ANALYTICAL);
  cc.nc(2);
  cc.np(10);
  cc.lambda({0.5, 0.25});
  cc.strength(10);
  return cc;
}

TakenEvent taken(msg::RunEventKind kind, const char* source, const char* run_id, bool genuine, uint32_t step = 0) {
  TakenEvent t;
  t.e.kind(kind);
  t.e.source(source);
  t.e.run_id(run_id);
  t.e.step(step);
  t.e.text("some text");
  t.recv_ns = 1000;
  t.src_ns = 900;
  t.genuine = genuine;
  return t;
}

constexpr LoopMatches kAllMatched{1, 1, 2, 1};

// 2 workers expected.
struct RecorderStartupTest : ::testing::Test {
  Completeness acct{2, 5s};
  RecorderStartup start{acct, 2};
};

TEST_F(RecorderStartupTest, WaitsForTheRunInfoEveryLoopWriterAndEveryWorkersConfiguration) {
  EXPECT_FALSE(start.done(kAllMatched)) << "no RunInfo yet";
  start.info(run_info("run-r", "replay"));
  EXPECT_FALSE(start.run_info()) << "a replay is no run to record";
  start.info(run_info("run-a"));
  ASSERT_TRUE(start.run_info());
  EXPECT_EQ(start.run_info()->run_id(), "run-a");
  start.config(config(1));
  EXPECT_FALSE(start.done(kAllMatched)) << "one configuration of two";
  start.config(config(1));
  EXPECT_FALSE(start.done(kAllMatched)) << "the same region again";
  start.config(config(2));
  EXPECT_TRUE(start.done(kAllMatched));
  EXPECT_EQ(start.configs().size(), 3u) << "each kept, to be stored once the run is open";
  for (const LoopMatches m : {LoopMatches{0, 1, 2, 1}, LoopMatches{1, 0, 2, 1}, LoopMatches{1, 1, 1, 1},
                              LoopMatches{1, 1, 2, 0}})
    EXPECT_FALSE(start.done(m));
  EXPECT_EQ(start.timeout_line({1, 0, 1, 0}),
            "start-up timeout: run info yes, plant 1, estimator 0, workers 1/2, blender 0, configs 2/2");
}

TEST_F(RecorderStartupTest, TheAnnouncedRunsGenuineStopEndsTheStartUpWithoutItsWriters) {
  start.info(run_info("run-a"));
  start.events().push_back(taken(msg::RunEventKind::EVENT_STOP, "plant", "run-a", /*genuine=*/false));
  start.events().push_back(taken(msg::RunEventKind::EVENT_STOP, "plant", "run-old", true));
  start.events().push_back(taken(msg::RunEventKind::EVENT_STOP, "blender", "run-a", true));
  EXPECT_FALSE(start.done({})) << "a foreign stop, another run's, another service's";
  start.events().push_back(taken(msg::RunEventKind::EVENT_STOP, "plant", "run-a", true));
  EXPECT_TRUE(start.done({}));
  EXPECT_EQ(start.timeout_line({}),
            "start-up timeout: run info yes, plant 0, estimator 0, workers 0/2, blender 0, configs 0/2");
}

// Run "run-a" open, 2 workers.
struct RunRecordTest : ::testing::Test {
  FakeClock clock;
  RecordingReporter rep;
  Completeness acct{2, 5s};
  RunSummary summary{qtw_model()};
  RunRecord record{acct, summary, kQtwSizes};
  const recording::SampleTimes when{1700000000000000000, 1699999999999000000};
  void SetUp() override { acct.begin("run-a"); }
};

TEST_F(RunRecordTest, SamplesOfTheRunBecomeRowsWithTheirTimesAndAreCounted) {
  msg::PlantState s = zero_state();
  s.run_id("run-a");
  s.step(7);
  s.t(0.7);
  s.x({1, 2, 3, 4, 5, 6});
  s.x_true({1.5, 0, 0, 0, 0, 0});
  s.disturbance({0.1, 0.2, 0.3});
  const auto r = record.sample(s, when, rep);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->step, 7);
  EXPECT_EQ(r->t, 0.7);
  EXPECT_EQ(r->x[5], 6.0);
  EXPECT_EQ(r->x_true[0], 1.5);
  EXPECT_EQ(r->disturbance[2], 0.3);
  EXPECT_EQ(r->times, when);
  EXPECT_EQ(acct.counts().states, 1u);
  EXPECT_EQ(acct.received_step(), 7u);

  msg::LocalControl l = zero_local();
  l.run_id("run-a");
  l.step(7);
  l.region(3);
  l.controller_id("oa3");
  l.iterations(4);
  l.solve_us(12.5);
  const auto lr = record.sample(l, when, rep);
  ASSERT_TRUE(lr);
  EXPECT_EQ(lr->region, 3);
  EXPECT_EQ(lr->controller_id, "oa3");
  EXPECT_EQ(lr->iterations, 4);
  EXPECT_EQ(lr->solve_us, 12.5);

  msg::Membership m = zero_membership();
  m.run_id("run-a");
  m.theta({0.1, 0.2});
  m.mu({0.25, 0.25, 0.25, 0.25});
  m.outside(true);
  const auto mr = record.sample(m, when, rep);
  ASSERT_TRUE(mr);
  EXPECT_EQ(mr->theta, (std::vector<double>{0.1, 0.2}));
  EXPECT_TRUE(mr->outside);

  msg::Command c = zero_command();
  c.run_id("run-a");
  c.regions_mask(0x0B);
  c.degraded(true);
  const auto cr = record.sample(c, when, rep);
  ASSERT_TRUE(cr);
  EXPECT_EQ(cr->regions_mask, 0x0B);
  EXPECT_TRUE(cr->degraded);

  EXPECT_EQ(acct.counts().local_controls, 1u);
  EXPECT_EQ(acct.counts().memberships, 1u);
  EXPECT_EQ(acct.counts().commands, 1u);
  EXPECT_TRUE(rep.refusals.empty());
}

TEST_F(RunRecordTest, AnotherRunsAndInvalidSamplesAreRefusedNotStored) {
  msg::PlantState s = zero_state();
  s.run_id("run-b");
  s.step(3);
  EXPECT_FALSE(record.sample(s, when, rep));
  s.run_id("run-a");
  s.x({std::nan(""), 0, 0, 0, 0, 0});
  EXPECT_FALSE(record.sample(s, when, rep));
  msg::Membership m = zero_membership();
  m.run_id("run-a");
  m.mu({2, 0, 0, 0});
  EXPECT_FALSE(record.sample(m, when, rep));
  ASSERT_EQ(rep.refusals.size(), 3u);
  EXPECT_EQ(rep.refusals[0].topic, "tsmpc/plant_state");
  EXPECT_EQ(rep.refusals[0].step, 3u);
  EXPECT_EQ(rep.refusals[0].reason, "run id 'run-b' is not the recorded run run-a");
  EXPECT_EQ(rep.refusals[1].reason, "non-finite x");
  EXPECT_EQ(rep.refusals[2].topic, "tsmpc/membership");
  EXPECT_EQ(rep.refusals[2].reason, "weight outside [0,1]");
  EXPECT_EQ(acct.counts().states, 0u);
  EXPECT_EQ(acct.counts().memberships, 0u);
}

TEST_F(RunRecordTest, ConfigurationsOfTheRunOrOfNoneAreStoredAtTheNewestStep) {
  msg::PlantState s = zero_state();
  s.run_id("run-a");
  s.step(12);
  ASSERT_TRUE(record.sample(s, when, rep));
  const auto r = record.config(config(2), rep);  // written before the first state: no run id
  ASSERT_TRUE(r);
  EXPECT_EQ(r->region, 2);
  EXPECT_EQ(r->controller_id, "oa2");
  EXPECT_EQ(r->method, "analytical");
  EXPECT_EQ(r->nc, 2);
  EXPECT_EQ(r->np, 10);
  EXPECT_EQ(r->lambda_json, "[0.5,0.25]");
  EXPECT_EQ(r->strength, 10);
  EXPECT_EQ(r->received_step, 12);
  EXPECT_TRUE(record.config(config(1, "run-a"), rep));
  EXPECT_FALSE(record.config(config(1, "run-b"), rep)) << "another run's: ignored";
  EXPECT_TRUE(rep.refusals.empty());
  EXPECT_FALSE(record.config(config(5), rep));
  ASSERT_EQ(rep.refusals.size(), 1u);
  EXPECT_EQ(rep.refusals[0].topic, "tsmpc/controller_config");
  EXPECT_EQ(rep.refusals[0].reason, "region 5 out of range 1..4");
}

TEST_F(RunRecordTest, EventsAreStoredAsWhatTheyAreAndOnlyGenuineOnesActedOn) {
  const auto forged = record.event(taken(msg::RunEventKind::EVENT_STOP, "plant", "run-a", false, 50), clock.now(), rep);
  ASSERT_TRUE(forged);
  EXPECT_EQ(forged->kind, "stop");
  EXPECT_EQ(forged->source, "foreign:plant");
  EXPECT_EQ(forged->text, "some text");
  EXPECT_EQ(forged->times, (recording::SampleTimes{1000, 900}));
  EXPECT_FALSE(acct.draining()) << "a forged stop ends nothing";
  EXPECT_FALSE(record.event(taken(msg::RunEventKind::EVENT_STOP, "plant", "run-b", true), clock.now(), rep))
      << "another run's";
  auto change = taken(msg::RunEventKind::EVENT_CONTROLLER_CHANGE, "blender", "", true, 4);
  change.e.region(2);
  change.e.from_controller("-");
  change.e.to_controller("oa2");
  change.e.strength(10);
  const auto c = record.event(change, clock.now(), rep);
  ASSERT_TRUE(c) << "an event of no run yet belongs to every run";
  ASSERT_TRUE(c->change);
  EXPECT_EQ(c->change->region, 2);
  EXPECT_EQ(c->change->from, "-");
  EXPECT_EQ(c->change->to, "oa2");
  EXPECT_EQ(c->change->strength, 10);
  const auto stop = record.event(taken(msg::RunEventKind::EVENT_STOP, "plant", "run-a", true, 50), clock.now(), rep);
  ASSERT_TRUE(stop);
  EXPECT_EQ(stop->source, "plant");
  EXPECT_FALSE(stop->change);
  EXPECT_EQ(acct.stop_steps(), 50u);
  EXPECT_EQ(acct.counts().events, 3u);
}

// After the last batch the recorder keeps its batch writer until each matched reader's observer
// said it took the batch (genuine viewed events; a foreign one or another kind counts nothing),
// or until the bound, and then says how many did not.
TEST(LastBatchAcks, DoneWhenEveryReaderSaidSoOrAtTheBound) {
  const Clock::time_point t0{};
  LastBatchAcks acks(2, t0 + 1s);
  EXPECT_FALSE(acks.done(t0));
  EXPECT_EQ(acks.left(t0 + 250ms), 750ms);
  acks.event(taken(msg::RunEventKind::EVENT_VIEWED, "bridge", "", /*genuine=*/false));
  acks.event(taken(msg::RunEventKind::EVENT_READY, "bridge", "", true));
  EXPECT_FALSE(acks.done(t0));
  acks.event(taken(msg::RunEventKind::EVENT_VIEWED, "bridge", "", true));
  EXPECT_FALSE(acks.done(t0 + 999ms));
  EXPECT_EQ(acks.shortfall(), "1 of 2 loop batch readers said that they took the last batch before the writer had to go");
  EXPECT_TRUE(acks.done(t0 + 1s)) << "the bound";
  EXPECT_EQ(acks.left(t0 + 2s), Clock::duration{0});
  acks.event(taken(msg::RunEventKind::EVENT_VIEWED, "bridge", "", true));
  EXPECT_TRUE(acks.done(t0));
  EXPECT_FALSE(acks.shortfall());
  EXPECT_TRUE(LastBatchAcks(0, t0).done(t0)) << "no reader matched: nothing to wait for";
}

TEST(RecorderRows, VerdictIsTheRecordersOwnEvent) {
  RecordingVerdict v;
  v.complete = false;
  v.steps = 100;
  v.json = R"({"reason":"drain timeout"})";
  const auto r = verdict_row(v);
  EXPECT_EQ(r.step, 100);
  EXPECT_EQ(r.kind, "recording_incomplete");
  EXPECT_EQ(r.source, "recorder");
  EXPECT_EQ(r.text, v.json);
  EXPECT_FALSE(r.change);
  EXPECT_FALSE(r.times);
}

TEST(RecorderRows, RunRowIsTheAnnouncedRunNotYetComplete) {
  const auto r = run_row(run_info("run-a"));
  EXPECT_EQ(r.run_id, "run-a");
  EXPECT_EQ(r.mode, "lockstep");
  EXPECT_EQ(r.scenario, "paper step");
  EXPECT_EQ(r.started_at, "2024-05-01T12:00:00.000Z");
  EXPECT_EQ(r.config_json, "{}");
  EXPECT_FALSE(r.ended_at);
  EXPECT_FALSE(r.complete);
}

TEST(RecorderRows, StoredTimesAreTheReceptionTimestampElseTheWallClock) {
  EXPECT_EQ(stored_times(5, 3), (recording::SampleTimes{5, 3}));
  const auto wall = std::chrono::duration_cast<std::chrono::nanoseconds>(
                        std::chrono::system_clock::now().time_since_epoch()).count();
  const auto t = stored_times(0, 3);
  EXPECT_GE(t.recv_ns, wall);
  EXPECT_LT(t.recv_ns, wall + std::chrono::nanoseconds(60s).count());
  EXPECT_EQ(t.src_ns, 3);
}

TEST(RecorderRows, WaitIsTheDrainsButNoLaterThanTheNextGreeting) {
  const FakeClock clock;
  const auto now = clock.now();
  EXPECT_FALSE(recorder_wait(std::nullopt, std::nullopt, now)) << "before the stop, no greeting due: until a sample";
  EXPECT_EQ(recorder_wait(50ms, std::nullopt, now), Clock::duration(50ms));
  EXPECT_EQ(recorder_wait(50ms, now + 20ms, now), Clock::duration(20ms));
  EXPECT_EQ(recorder_wait(std::nullopt, now + 100ms, now), Clock::duration(100ms));
  EXPECT_EQ(recorder_wait(50ms, now - 1ms, now), Clock::duration::zero()) << "overdue: at once";
}

TEST(RecorderRows, LastLineSaysWhatWasRecordedAndCommitted) {
  RecordedCounts n;
  n.states = 100;
  n.memberships = 100;
  n.local_controls = 400;
  n.commands = 100;
  n.events = 12;
  recording::WriterStats st;
  st.rows_committed = 712;
  st.batches = 9;
  EXPECT_EQ(recorded_line(true, "run-a", n, st, ""),
            "recorded run run-a: 100 states, 100 memberships, 400 local controls, 100 commands, 12 events; "
            "712 rows committed in 9 batches, 0 failed");
  st.rows_failed = 2;
  EXPECT_EQ(recorded_line(false, "run-a", n, st, "UNIQUE constraint failed"),
            "interrupted run run-a: 100 states, 100 memberships, 400 local controls, 100 commands, 12 events; "
            "712 rows committed in 9 batches, 2 failed (UNIQUE constraint failed)");
  n.local_controls = 401;
  n.local_repeats = 1;
  st.rows_failed = 0;
  EXPECT_EQ(recorded_line(true, "run-a", n, st, ""),
            "recorded run run-a: 100 states, 100 memberships, 401 local controls (1 of a (step, region) already held), "
            "100 commands, 12 events; 712 rows committed in 9 batches, 0 failed");
}

TEST(RecorderRows, WriterLostEventNamesTheReleasedWriterInItsTypedField) {
  const auto e = writer_lost_event("01.0f.aa|0.0.4.2", "alive 4, matched 5", 506);
  EXPECT_EQ(e.kind(), msg::RunEventKind::EVENT_WRITER_LOST);
  EXPECT_EQ(e.step(), 506u);
  EXPECT_EQ(e.writer().to_string(), "01.0f.aa|0.0.4.2");
  EXPECT_EQ(e.text().to_string(), "local_control writer 01.0f.aa|0.0.4.2 lost (alive 4, matched 5), released");
  EXPECT_FALSE(dds::is_diagnostic(e.kind())) << "on run_event, which the blender reads";
  EXPECT_STREQ(dds::to_string(e.kind()), "writer_lost");
}

TEST(RecorderRows, NoWriterMatchedIsEveryLoopWriterGone) {
  EXPECT_TRUE(LoopMatches{}.none());
  EXPECT_FALSE((LoopMatches{0, 0, 1, 0}.none()));
  EXPECT_FALSE(kAllMatched.none());
}

}  // namespace
}  // namespace tsmpc::loop
