// The recorder's completeness accounting (loop::Completeness) and its end-of-run summary
// (loop::RunSummary).
#include <gtest/gtest.h>

#include <cmath>

#include "fakes.hpp"
#include "loop/completeness.hpp"
#include "loop/run_summary.hpp"

namespace tsmpc::loop {
namespace {

using namespace std::chrono_literals;
using test::FakeClock;
using test::RecordingReporter;

msg::RunEvent written_event(const char* source, const char* topic, uint64_t n) {
  msg::RunEvent e;
  e.kind(msg::RunEventKind::EVENT_WRITTEN);
  e.source(source);
  e.text(std::string("{\"topic\":\"") + topic + "\",\"written\":" + std::to_string(n) + "}");
  return e;
}

msg::RunEvent stop_event(const char* source, uint32_t steps) {
  msg::RunEvent e;
  e.kind(msg::RunEventKind::EVENT_STOP);
  e.source(source);
  e.step(steps);
  return e;
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// 2 workers, 5 s drain, run "run-a"; `steps` steps recorded on every topic.
struct CompletenessTest : ::testing::Test {
  FakeClock clock;
  RecordingReporter rep;
  Completeness acct{2, 5s};
  void SetUp() override { acct.begin("run-a"); }
  void record_steps(uint32_t steps, bool last_command = true, int last_locals = 2) {
    for (uint32_t k = 0; k < steps; ++k) {
      const bool last = k + 1 == steps;
      acct.recorded(LoopTopic::plant_state, k);
      acct.recorded(LoopTopic::membership, k);
      for (int w = 0; w < (last ? last_locals : 2); ++w) acct.recorded_local(k, w + 1);
      if (!last || last_command) acct.recorded(LoopTopic::command, k);
    }
  }
  std::optional<RecordingVerdict> check(bool writers_gone = false, ForeignCounts f = {}, uint64_t intrusions = 0) {
    return acct.check(writers_gone, f, intrusions, clock.now(), rep);
  }
};

TEST_F(CompletenessTest, CompleteRunEndsAsSoonAsEverySampleIsHeld) {
  record_steps(3);
  EXPECT_FALSE(check());  // not stopped: no verdict however much is held
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  ASSERT_EQ(rep.logs.size(), 1u);
  EXPECT_EQ(rep.logs[0], "info stop event: 3 steps; draining");
  const auto v = check();
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->complete);
  EXPECT_STREQ(v->kind(), "recording_complete");
  EXPECT_EQ(v->reason, "complete");
  EXPECT_EQ(v->steps, 3u);
  EXPECT_EQ(v->json,
            R"({"commands":3,"expected_local_controls":6,"foreign_samples":{"command":0,"local_control":0,)"
            R"("membership":0,"plant_state":0},"intrusions":0,"local_control_pairs":6,"local_control_repeats":0,)"
            R"("local_controls":6,"memberships":3,"reason":"complete",)"
            R"("states":3,"steps":3,"written":{"commands":null,"local_controls":null,"memberships":null,"states":null}})");
  EXPECT_EQ(rep.logs.back(), "info drained: every sample of the 3 steps recorded");
  EXPECT_EQ(acct.counts().events, 1u);
  EXPECT_EQ(acct.received_step(), 2u);
}

// A region answers a step once however many rows it has: a standby's answer taken before the
// owner's, or both around a failover, repeat a (step, region) and never stand in for another.
// The rows are as many as one per pair, yet one pair is missing: incomplete, said as pairs.
TEST_F(CompletenessTest, ARepeatedAnswerNeverStandsInForAMissingOne) {
  for (uint32_t k = 0; k < 3; ++k) {
    acct.recorded(LoopTopic::plant_state, k);
    acct.recorded(LoopTopic::membership, k);
    acct.recorded(LoopTopic::command, k);
    acct.recorded_local(k, 1);
    if (k != 2) acct.recorded_local(k, 2);
  }
  acct.recorded_local(0, 2);  // region 2's step 0 twice
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  EXPECT_EQ(acct.counts().local_controls, 6u);
  EXPECT_EQ(acct.counts().local_pairs, 5u);
  EXPECT_EQ(acct.counts().local_repeats, 1u);
  EXPECT_FALSE(acct.complete());
  // The written counts of every writer (a standby's included) do not make it complete either.
  acct.event(written_event("mpc-worker-1", "tsmpc/local_control", 3), true, clock.now(), rep);
  acct.event(written_event("mpc-worker-2", "tsmpc/local_control", 3), true, clock.now(), rep);
  acct.event(written_event("mpc-worker-2", "tsmpc/local_control", 4), true, clock.now(), rep);
  EXPECT_FALSE(acct.complete());
  clock.advance(5s);
  const auto v = check();
  ASSERT_TRUE(v);
  EXPECT_FALSE(v->complete);
  EXPECT_TRUE(has(v->json, R"("local_control_pairs":5,"local_control_repeats":1,"local_controls":6)")) << v->json;
  EXPECT_EQ(rep.logs.back(),
            "warn recording incomplete (drain timeout): states 3/3, memberships 3/3, local 5/6, commands 3/3");
  // The missing answer arrives late: complete.
  acct.recorded_local(2, 2);
  EXPECT_TRUE(acct.complete());
}

TEST_F(CompletenessTest, MissingSampleArrivingLateCompletesTheRecording) {
  record_steps(3, /*last_command=*/false);
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  EXPECT_FALSE(acct.complete());
  EXPECT_FALSE(check());
  clock.advance(4s);
  EXPECT_FALSE(check());
  acct.recorded(LoopTopic::command, 2);  // the last command, late but within the drain
  const auto v = check();
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->complete);
  EXPECT_EQ(v->reason, "complete");
}

TEST_F(CompletenessTest, DrainTimeoutIsIncompleteAndSaysWhatIsMissing) {
  record_steps(3, true, /*last_locals=*/1);
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  clock.advance(4999ms);
  EXPECT_FALSE(check());
  clock.advance(1ms);
  const auto v = check();
  ASSERT_TRUE(v);
  EXPECT_FALSE(v->complete);
  EXPECT_STREQ(v->kind(), "recording_incomplete");
  EXPECT_EQ(v->reason, "drain timeout");
  EXPECT_TRUE(has(v->json, R"("local_controls":5)")) << v->json;
  EXPECT_TRUE(has(v->json, R"("expected_local_controls":6)")) << v->json;
  EXPECT_TRUE(has(v->json, R"("reason":"drain timeout")")) << v->json;
  EXPECT_EQ(rep.logs.back(),
            "warn recording incomplete (drain timeout): states 3/3, memberships 3/3, local 5/6, commands 3/3");
}

TEST_F(CompletenessTest, WritersGoneEndsTheDrainAfterOneMoreTake) {
  record_steps(2, /*last_command=*/false);
  acct.event(stop_event("plant", 2), true, clock.now(), rep);
  EXPECT_FALSE(check(/*writers_gone=*/true));  // one more take: what they acked may still be in the histories
  const auto v = check(true);
  ASSERT_TRUE(v);
  EXPECT_FALSE(v->complete);
  EXPECT_EQ(v->reason, "writers gone");
  EXPECT_TRUE(has(rep.logs.back(), "recording incomplete (every loop writer is gone): states 2/2")) << rep.logs.back();
  EXPECT_TRUE(has(rep.logs.back(), "commands 1/2")) << rep.logs.back();
}

TEST_F(CompletenessTest, WritersBackBeforeTheSecondTakeKeepTheDrainGoing) {
  record_steps(2, false);
  acct.event(stop_event("plant", 2), true, clock.now(), rep);
  EXPECT_FALSE(check(true));
  EXPECT_FALSE(check(false));
  EXPECT_FALSE(check(true));  // gone again: one more take first
  EXPECT_TRUE(check(true));
}

TEST_F(CompletenessTest, SamplesAndEventsOfAnotherRunAreNotTheRecordedRun) {
  EXPECT_TRUE(acct.own_run("run-a", "plant_state", 4, rep));
  EXPECT_TRUE(rep.refusals.empty());
  EXPECT_FALSE(acct.own_run("run-b", "command", 7, rep));
  ASSERT_EQ(rep.refusals.size(), 1u);
  EXPECT_EQ(rep.refusals[0].topic, "command");
  EXPECT_EQ(rep.refusals[0].step, 7u);
  EXPECT_EQ(rep.refusals[0].reason, "run id 'run-b' is not the recorded run run-a");
  EXPECT_TRUE(acct.own_event("run-a"));
  EXPECT_TRUE(acct.own_event(""));  // written before the service knew the run
  EXPECT_FALSE(acct.own_event("run-b"));
}

TEST_F(CompletenessTest, OnlyThePlantsFirstGenuineStopStartsTheDrain) {
  acct.event(stop_event("blender", 3), true, clock.now(), rep);
  acct.event(stop_event("plant", 3), /*genuine=*/false, clock.now(), rep);
  EXPECT_FALSE(acct.draining());
  EXPECT_FALSE(acct.wait_for(clock.now()));  // before the stop: wait for samples
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  clock.advance(1s);
  acct.event(stop_event("plant", 9), true, clock.now(), rep);  // a repeat changes neither count nor deadline
  EXPECT_EQ(acct.stop_steps(), 3u);
  EXPECT_EQ(acct.counts().events, 4u);
  EXPECT_EQ(acct.wait_for(clock.now()), Clock::duration(50ms));
  clock.advance(3980ms);
  EXPECT_EQ(acct.wait_for(clock.now()), Clock::duration(20ms));
  record_steps(3);
  EXPECT_TRUE(check());
}

TEST_F(CompletenessTest, ForeignSamplesAndIntrusionsAreCountedInTheVerdict) {
  record_steps(1);
  acct.event(stop_event("plant", 1), true, clock.now(), rep);
  const auto v = check(false, ForeignCounts{.plant_state = 1, .membership = 0, .local_control = 3, .command = 2}, 4);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->complete);  // stored apart: they neither complete nor spoil the run
  EXPECT_TRUE(has(v->json, R"("foreign_samples":{"command":2,"local_control":3,"membership":0,"plant_state":1})"))
      << v->json;
  EXPECT_TRUE(has(v->json, R"("intrusions":4)")) << v->json;
}

// Under loss a best-effort loop reader that lost a state never answers it: the estimator wrote 2
// memberships and one worker 2 local controls for 3 steps. Once every writer told what it wrote
// (genuine written events), holding that is complete; before, and with a writer silent or
// foreign, one sample per step is asked for.
TEST_F(CompletenessTest, WhatTheWritersWroteIsCompleteOnceTheyAllTold) {
  for (uint32_t k = 0; k < 3; ++k) {
    acct.recorded(LoopTopic::plant_state, k);
    acct.recorded(LoopTopic::command, k);
    acct.recorded_local(k, 1);
    if (k != 1) acct.recorded(LoopTopic::membership, k), acct.recorded_local(k, 2);
  }
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  EXPECT_FALSE(check()) << "one per step asked for while no writer told";
  EXPECT_EQ(acct.expected(LoopTopic::membership), 3u);
  acct.event(written_event("plant", "tsmpc/plant_state", 3), true, clock.now(), rep);
  acct.event(written_event("estimator", "tsmpc/membership", 2), true, clock.now(), rep);
  acct.event(written_event("blender", "tsmpc/command", 3), true, clock.now(), rep);
  acct.event(written_event("mpc-worker-1", "tsmpc/local_control", 3), true, clock.now(), rep);
  acct.event(written_event("intruder", "tsmpc/local_control", 2), false, clock.now(), rep);  // foreign: not counted
  EXPECT_EQ(acct.expected(LoopTopic::membership), 2u);
  EXPECT_EQ(acct.expected(LoopTopic::local_control), 6u) << "one worker of two told";
  EXPECT_FALSE(check());
  acct.event(written_event("mpc-worker-2", "tsmpc/local_control", 2), true, clock.now(), rep);
  EXPECT_EQ(acct.expected(LoopTopic::local_control), 5u);
  const auto v = check();
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->complete);
  EXPECT_TRUE(has(v->json, R"("written":{"commands":3,"local_controls":5,"memberships":2,"states":3})")) << v->json;
  EXPECT_EQ(rep.logs.back(),
            "info drained: every sample written recorded (states 3/3, memberships 2/3, local 5/6, commands 3/3 of one "
            "per step: the rest were never written, their states lost on the way)");
}

// A writer that wrote more than was recorded: incomplete, whatever one per step would say.
TEST_F(CompletenessTest, WrittenButNotRecordedIsIncomplete) {
  record_steps(3);
  acct.event(written_event("estimator", "tsmpc/membership", 4), true, clock.now(), rep);  // one written again
  acct.event(written_event("plant", "tsmpc/plant_state", 3), true, clock.now(), rep);
  acct.event(written_event("blender", "tsmpc/command", 3), true, clock.now(), rep);
  acct.event(written_event("mpc-worker-1", "tsmpc/local_control", 3), true, clock.now(), rep);
  acct.event(written_event("mpc-worker-2", "tsmpc/local_control", 3), true, clock.now(), rep);
  acct.event(stop_event("plant", 3), true, clock.now(), rep);
  EXPECT_FALSE(acct.complete());
  clock.advance(5s);
  const auto v = check();
  ASSERT_TRUE(v);
  EXPECT_FALSE(v->complete);
  EXPECT_TRUE(has(v->json, R"("memberships":4)")) << v->json;
}

// A malformed written event is logged and not counted.
TEST_F(CompletenessTest, MalformedWrittenEventIsNotCounted) {
  msg::RunEvent e = written_event("estimator", "tsmpc/membership", 2);
  e.text("{\"topic\":\"tsmpc/membership\",\"written\":-1}");
  acct.event(e, true, clock.now(), rep);
  e.text("not json");
  acct.event(e, true, clock.now(), rep);
  EXPECT_EQ(acct.written().writers[static_cast<std::size_t>(LoopTopic::membership)], 0);
  ASSERT_EQ(rep.logs.size(), 2u);
  EXPECT_TRUE(has(rep.logs[0], "a written event of estimator is malformed, not counted")) << rep.logs[0];
}

TEST(Completeness, StartupCountsDistinctRegionsInRange) {
  Completeness acct(4, 5s);
  for (int r : {1, 2, 2, 0, 5, 255, 4}) acct.config_seen(r);
  EXPECT_EQ(acct.config_regions(), 3);
  EXPECT_EQ(acct.received_step(), 0u);  // no state yet
}

TEST(RunSummary, NothingBeforeAState) { EXPECT_TRUE(RunSummary(test::qtw_model()).lines(0.01).empty()); }

TEST(RunSummary, StepIndexesOverTheLastReferenceSegment) {
  RunSummary s(test::qtw_model());
  // phi steps from 0 to 1 at step 2 and follows it; theta never gets a reference step; psi has a
  // hole (NaN) in its last segment.
  for (uint32_t k = 0; k < 40; ++k) {
    const double phi = k < 2 ? 0.0 : 1.0 - std::exp(-0.5 * (k - 1));
    const double psi = k == 30 ? NAN : k >= 2 ? 0.1 : 0.0;
    s.state(k, {phi, 0, 0, 0, psi, 0}, {k >= 2 ? 1.0 : 0.0, 0.0, k >= 2 ? 0.1 : 0.0});
  }
  s.solve(10);
  s.solve(30);
  const auto lines = s.lines(0.01);
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_TRUE(has(lines[0], "final tracking error (y_des - y at step 39): phi ")) << lines[0];
  EXPECT_TRUE(has(lines[1], "phi: RT ")) << lines[1];
  EXPECT_TRUE(has(lines[1], "(step at 0.020 s)")) << lines[1];
  EXPECT_EQ(lines[2], "theta: step indexes not computed (no step in the segment)");
  EXPECT_EQ(lines[3], "psi: step indexes not computed (missing states)");
  EXPECT_TRUE(has(lines[4], "QP solve time: median ")) << lines[4];
  EXPECT_TRUE(has(lines[4], "over 2 solves")) << lines[4];
}

}  // namespace
}  // namespace tsmpc::loop
