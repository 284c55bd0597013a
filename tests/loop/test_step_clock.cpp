// tsmpc::loop::StepClock: the plant's step clock, walked through with a fake clock and a plant
// that records what it is told (no DDS, no CVODE); PlantModel on the real configuration.
#include <gtest/gtest.h>

#include <cmath>

#include "control/config.hpp"
#include "fakes.hpp"
#include "loop/plant_model.hpp"
#include "loop/step_clock.hpp"

namespace loop = tsmpc::loop;
namespace msg = tsmpc::msg;
namespace control = tsmpc::control;
using loop::StepClock;
using loop::test::FakeClock;
using loop::test::RecordingReporter;
using namespace std::chrono_literals;

namespace {

class RecordingPlant : public StepClock::Plant {
 public:
  void publish(uint32_t k) override { published.push_back(k); }
  void apply(const control::InputVec& u) override { applied.push_back(u[0]); }
  std::vector<uint32_t> published;
  std::vector<double> applied;  // u[0] of each command applied
};

msg::Command command(uint32_t k, double u0, bool degraded = false, const std::string& run = "run-1") {
  msg::Command c;
  c.run_id(run);
  c.step(k);
  c.u({u0, 0.0, 0.0});
  c.degraded(degraded);
  return c;
}

struct ClockRig {
  explicit ClockRig(bool realtime, uint32_t steps = 5, loop::LateCommand late = loop::LateCommand::never_applied)
      : clock_({realtime, steps, "run-1", 10ms, 2.0, control::InputVec(Eigen::Vector3d(-1.0, 0.0, 0.0)), "tsmpc/command", late}, plant, rep) {}
  FakeClock clock;
  RecordingPlant plant;
  RecordingReporter rep;
  StepClock clock_;
};

}  // namespace

TEST(StepClock, LockstepAppliesEachCommandAndPublishesTheNextState) {
  ClockRig f(false, 3);
  f.clock_.start(f.clock.now());
  EXPECT_EQ(f.plant.published, (std::vector<uint32_t>{0}));
  EXPECT_FALSE(f.clock_.lockstep_step(f.clock.now())) << "a delivery without u(0) changes nothing";
  EXPECT_TRUE(f.plant.applied.empty());
  for (uint32_t k = 0; k < 3; ++k) {
    f.clock_.command(command(k, 10.0 + k, k == 1));
    EXPECT_EQ(f.clock_.lockstep_step(f.clock.now()), k == 2) << "step " << k;
  }
  EXPECT_EQ(f.plant.published, (std::vector<uint32_t>{0, 1, 2})) << "no state after the last step";
  EXPECT_EQ(f.plant.applied, (std::vector<double>{10.0, 11.0, 12.0}));
  EXPECT_FALSE(f.clock_.running());
  EXPECT_EQ(f.clock_.step(), 3u);
  EXPECT_EQ(f.clock_.counts().on_time, 3u);
  EXPECT_EQ(f.clock_.counts().degraded, 1u);
  EXPECT_FALSE(f.clock_.lockstep_due(f.clock.now())) << "the run is over";
  EXPECT_FALSE(f.clock_.fault());
  EXPECT_TRUE(f.rep.events.empty());
}

TEST(StepClock, LockstepRefusesWrongStepWrongRunDuplicateAndInvalidCommands) {
  ClockRig f(false);
  f.clock_.start(f.clock.now());
  f.clock_.command(command(1, 1.0));                    // the future
  f.clock_.command(command(0, 2.0, false, "run-other"));  // another run
  f.clock_.command(command(0, 3.0), std::string("u[1] is NaN"));
  f.clock_.command(command(0, 4.0));
  f.clock_.command(command(0, 5.0));  // duplicate in the same delivery
  f.clock_.lockstep_step(f.clock.now());
  f.clock_.command(command(0, 6.0));  // the past: lockstep has no late commands
  f.clock_.lockstep_step(f.clock.now());
  EXPECT_EQ(f.plant.applied, (std::vector<double>{4.0}));
  ASSERT_EQ(f.rep.refusals.size(), 5u);
  EXPECT_EQ(f.rep.refusals[0].reason, "step 1 != expected 0");
  EXPECT_EQ(f.rep.refusals[1].reason, "run id 'run-other' is not run-1");
  EXPECT_EQ(f.rep.refusals[2].reason, "u[1] is NaN");
  EXPECT_EQ(f.rep.refusals[3].reason, "duplicate command");
  EXPECT_EQ(f.rep.refusals[4].reason, "step 0 != expected 1");
  EXPECT_EQ(f.rep.refusals[4].topic, "tsmpc/command");
  EXPECT_EQ(f.clock_.counts().late, 0u);
}

TEST(StepClock, LockstepWithoutACommandWithinTheStepTimeoutIsAFault) {
  ClockRig f(false);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  EXPECT_EQ(f.clock_.lockstep_due(t0), t0 + 2s);
  f.clock.advance(1500ms);
  f.clock_.command(command(0, 1.0));
  f.clock_.lockstep_step(f.clock.now());  // progress moves the deadline
  EXPECT_EQ(f.clock_.lockstep_due(f.clock.now()), t0 + 3500ms);
  f.clock.advance(1999ms);
  EXPECT_TRUE(f.clock_.lockstep_due(f.clock.now()));
  f.clock.advance(1ms);
  EXPECT_FALSE(f.clock_.lockstep_due(f.clock.now()));
  EXPECT_TRUE(f.clock_.fault());
  EXPECT_FALSE(f.clock_.running());
  ASSERT_EQ(f.rep.count(msg::RunEventKind::EVENT_FAULT), 1);
  EXPECT_EQ(f.rep.events[0].step(), 1u);
  EXPECT_EQ(f.rep.events[0].text(), "no command within the step timeout");
  EXPECT_EQ(f.rep.logs.back(), "error step 1: no command within 2 s");
  f.clock_.command(command(1, 2.0));  // too late: the run ended
  EXPECT_FALSE(f.clock_.lockstep_step(f.clock.now()));
  EXPECT_EQ(f.plant.applied.size(), 1u);
  EXPECT_EQ(f.clock_.step(), 1u);
}

TEST(StepClock, RealtimeTicksEveryPeriodAndCountsOverruns) {
  ClockRig f(true);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  EXPECT_TRUE(f.plant.published.empty()) << "realtime publishes state 0 at tick 0";
  EXPECT_EQ(f.clock_.realtime_due(), t0);
  f.clock_.realtime_tick(t0);
  EXPECT_EQ(f.clock_.realtime_due(), t0 + 10ms) << "the end of period 0";
  f.clock_.command(command(0, 1.0));
  EXPECT_FALSE(f.clock_.realtime_command());
  EXPECT_EQ(f.clock_.realtime_due(), t0 + 10ms) << "tick 1";
  f.clock_.realtime_tick(t0 + 15ms);  // P/2 late: not yet an overrun
  EXPECT_EQ(f.clock_.counts().overruns, 0u);
  f.clock_.realtime_tick(t0 + 25ms + 1us);  // ends period 1, then state 2 more than P/2 after tick 2
  EXPECT_EQ(f.clock_.counts().overruns, 1u);
  EXPECT_EQ(f.plant.published, (std::vector<uint32_t>{0, 1, 2}));
}

TEST(StepClock, RealtimeHoldsTheLatestCommandWhenUkIsMissing) {
  ClockRig f(true);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  f.clock_.realtime_tick(t0);
  f.clock_.realtime_tick(t0 + 10ms);  // no u(0): u(-1) from the scenario is held
  f.clock_.command(command(1, 7.0));
  f.clock_.realtime_command();
  f.clock_.realtime_tick(t0 + 20ms);
  f.clock_.realtime_tick(t0 + 30ms);  // no u(2): u(1) held
  EXPECT_EQ(f.plant.applied, (std::vector<double>{-1.0, 7.0, 7.0}));
  EXPECT_EQ(f.clock_.counts().missed, 2u);
  EXPECT_EQ(f.clock_.counts().on_time, 1u);
  ASSERT_EQ(f.rep.count(msg::RunEventKind::EVENT_DEADLINE_MISS), 2);
  EXPECT_EQ(f.rep.events[1].step(), 2u);
  EXPECT_EQ(f.rep.events[1].text(), "command u(k) not received within the period; latest command held");
  ASSERT_EQ(f.rep.logs.size(), 2u);
  EXPECT_EQ(f.rep.logs[0], "warn step 0: command missed its period, holding the latest (step none) [1 missed]");
  EXPECT_EQ(f.rep.logs[1], "warn step 2: command missed its period, holding the latest (step 1) [2 missed]");
}

// The default: a command for a closed step, reordered or not, is counted and never applied; a
// missed period holds the last command applied.
TEST(StepClock, ALateCommandIsCountedAndNeverApplied) {
  ClockRig f(true, 10);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  for (int i = 0; i <= 3; ++i) f.clock_.realtime_tick(t0 + i * 10ms);  // steps 0..2 missed, period 3 open
  ASSERT_EQ(f.clock_.counts().missed, 3u);
  f.clock_.command(command(2, 22.0));
  f.clock_.command(command(0, 20.0));  // reordered: older than the late u(2)
  EXPECT_FALSE(f.clock_.realtime_command()) << "no u(3)";
  f.clock_.realtime_tick(t0 + 40ms);
  EXPECT_EQ(f.plant.applied, (std::vector<double>{-1.0, -1.0, -1.0, -1.0})) << "u0 held: no command was applied";
  EXPECT_FALSE(f.clock_.latest_step());
  EXPECT_EQ(f.clock_.counts().late, 2u);
  EXPECT_EQ(f.rep.count(msg::RunEventKind::EVENT_LATE_SAMPLE), 2);
  ASSERT_EQ(f.rep.events.size(), 6u);  // 4 misses and 2 late samples, in order
  EXPECT_EQ(f.rep.events[3].kind(), msg::RunEventKind::EVENT_LATE_SAMPLE);
  EXPECT_EQ(f.rep.events[3].step(), 2u);
  EXPECT_EQ(f.rep.events[4].step(), 0u);
  EXPECT_TRUE(f.rep.refusals.empty());

  f.clock_.command(command(4, 44.0));  // period 4: u(4) on time, then a late u(3), one delivery
  f.clock_.command(command(3, 33.0));
  f.clock_.realtime_command();
  f.clock_.realtime_tick(t0 + 50ms);
  f.clock_.realtime_tick(t0 + 60ms);  // no u(5): u(4), the last applied, is held, not u(3)
  EXPECT_EQ(f.plant.applied, (std::vector<double>{-1.0, -1.0, -1.0, -1.0, 44.0, 44.0}));
  EXPECT_EQ(f.clock_.latest_step(), 4u);
  EXPECT_EQ(f.clock_.counts().late, 3u);
  EXPECT_EQ(f.clock_.counts().on_time, 1u);
}

// The alternative of the network study: a late command is held from then on if it is newer.
TEST(StepClock, HeldIfNewerALateCommandBecomesTheLatestOnlyIfItIsNewer) {
  ClockRig f(true, 10, loop::LateCommand::held_if_newer);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  for (int i = 0; i <= 3; ++i) f.clock_.realtime_tick(t0 + i * 10ms);  // steps 0..2 missed, period 3 open
  ASSERT_EQ(f.clock_.counts().missed, 3u);
  f.clock_.command(command(2, 22.0));
  f.clock_.command(command(0, 20.0));  // late, and older than u(2): counted, not held
  EXPECT_FALSE(f.clock_.realtime_command()) << "no u(3)";
  EXPECT_EQ(f.plant.applied.size(), 3u);
  f.clock_.realtime_tick(t0 + 40ms);
  EXPECT_EQ(f.plant.applied.back(), 22.0) << "the late u(2) is held at step 3";
  EXPECT_EQ(f.clock_.latest_step(), 2u);
  EXPECT_EQ(f.clock_.counts().late, 2u);
  EXPECT_EQ(f.rep.count(msg::RunEventKind::EVENT_LATE_SAMPLE), 2);
  EXPECT_TRUE(f.rep.refusals.empty());

  f.clock_.command(command(4, 44.0));  // period 4: u(4) on time, then a late u(3), one delivery
  f.clock_.command(command(3, 33.0));
  f.clock_.realtime_command();
  EXPECT_EQ(f.plant.applied.back(), 44.0);
  EXPECT_EQ(f.clock_.latest_step(), 4u) << "u(4) applied at step 4 is newer than the late u(3)";
}

TEST(StepClock, RealtimeRefusesDuplicatesAndFutureSteps) {
  ClockRig f(true);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  f.clock_.realtime_tick(t0);
  f.clock_.command(command(1, 1.0));
  f.clock_.command(command(0, 2.0));
  f.clock_.command(command(0, 3.0));
  f.clock_.realtime_command();
  EXPECT_EQ(f.plant.applied, (std::vector<double>{2.0}));
  ASSERT_EQ(f.rep.refusals.size(), 2u);
  EXPECT_EQ(f.rep.refusals[0].reason, "step 1 != expected 0");
  EXPECT_EQ(f.rep.refusals[1].reason, "duplicate command");
  f.clock_.realtime_tick(t0 + 10ms);
  f.clock_.command(command(0, 4.0));  // the same u(0) again, after its period: late, not newer
  f.clock_.realtime_command();
  f.clock_.realtime_tick(t0 + 20ms);
  EXPECT_EQ(f.clock_.counts().late, 1u);
  EXPECT_EQ(f.plant.applied.back(), 2.0);
}

TEST(StepClock, RealtimeOnTheReceiveThreadAppliesUkAtOnceAndTicksOncePerPeriod) {
  ClockRig f(true, 3);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  EXPECT_EQ(f.clock_.realtime_due(), t0) << "state 0 is due at tick 0";
  EXPECT_FALSE(f.clock_.realtime_command()) << "no period is open before state 0";
  f.clock_.realtime_tick(t0);
  EXPECT_EQ(f.plant.published, (std::vector<uint32_t>{0}));
  EXPECT_EQ(f.clock_.realtime_due(), t0 + 10ms) << "the open period's end";
  f.clock_.realtime_tick(t0 + 9ms);  // early: nothing
  EXPECT_EQ(f.plant.published.size(), 1u);
  EXPECT_TRUE(f.plant.applied.empty());

  // u(0) arrives on the receive thread: applied at once, the next wake-up is tick 1.
  f.clock.advance(3ms);
  f.clock_.command(command(0, 5.0));
  EXPECT_FALSE(f.clock_.realtime_command());
  EXPECT_EQ(f.plant.applied, (std::vector<double>{5.0}));
  EXPECT_EQ(f.clock_.realtime_due(), t0 + 10ms);
  EXPECT_FALSE(f.clock_.realtime_command()) << "u(0) is applied once";
  f.clock_.realtime_tick(t0 + 10ms);
  EXPECT_EQ(f.plant.published, (std::vector<uint32_t>{0, 1}));

  // No u(1): at tick 2 its period ends (u(0) held, a miss) and state 2 is published, one wake-up.
  f.clock_.realtime_tick(t0 + 20ms);
  EXPECT_EQ(f.plant.applied, (std::vector<double>{5.0, 5.0}));
  EXPECT_EQ(f.clock_.counts().missed, 1u);
  EXPECT_EQ(f.plant.published, (std::vector<uint32_t>{0, 1, 2}));
  f.clock_.command(command(1, 6.0));  // u(1) late: counted, never applied
  EXPECT_FALSE(f.clock_.realtime_command());
  EXPECT_EQ(f.clock_.counts().late, 1u);
  f.clock_.command(command(2, 7.0));
  EXPECT_TRUE(f.clock_.realtime_command()) << "u(2) ends the last period, and the run";
  EXPECT_FALSE(f.clock_.realtime_due());
  EXPECT_EQ(f.plant.applied, (std::vector<double>{5.0, 5.0, 7.0}));
  EXPECT_EQ(f.clock_.counts().on_time, 2u);
  EXPECT_EQ(f.plant.published.size(), 3u) << "no state after the last step";
}

TEST(StepClock, RepeatedMissesAreLoggedRateLimitedButAlwaysReported) {
  ClockRig f(true, 30);
  const auto t0 = f.clock.now();
  f.clock_.start(t0);
  for (int i = 0; f.clock_.running(); ++i) f.clock_.realtime_tick(t0 + i * 10ms);
  EXPECT_EQ(f.clock_.counts().missed, 30u);
  EXPECT_EQ(f.rep.count(msg::RunEventKind::EVENT_DEADLINE_MISS), 30);
  EXPECT_EQ(f.rep.logs.size(), 20u);
  EXPECT_EQ(f.clock_.step(), 30u);
}

TEST(StepClock, TheRealtimePeriodMustBeTheScenariosTs) {
  EXPECT_TRUE(StepClock::period_fits(0.01, 0.01));
  EXPECT_TRUE(StepClock::period_fits(0.001 + 1e-13, 0.001));
  EXPECT_FALSE(StepClock::period_fits(0.002, 0.001));
  EXPECT_FALSE(StepClock::period_fits(0.1, 0.01));
}

TEST(PlantModel, StatesCarryTheReferenceAndTheLastCommandApplied) {
  const control::SystemConfig cfg = control::load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  std::vector<msg::PlantState> written;
  loop::PlantModel m(cfg, "run-1", [&](const msg::PlantState& s) { written.push_back(s); });
  m.publish(0);
  const control::InputVec u = Eigen::Vector3d(0.1, 0.2, 0.3);
  m.apply(u);
  m.publish(1);
  ASSERT_EQ(written.size(), 2u);
  EXPECT_EQ(written[0].run_id(), "run-1");
  EXPECT_EQ(written[1].step(), 1u);
  EXPECT_DOUBLE_EQ(written[1].t(), cfg.scenario.Ts);
  const control::OutputVec y = cfg.scenario.reference_at(1);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(written[1].y_des()[static_cast<std::size_t>(i)], y[i]);
    EXPECT_EQ(written[1].u_prev()[static_cast<std::size_t>(i)], u[i]);
    EXPECT_EQ(written[0].u_prev()[static_cast<std::size_t>(i)], cfg.scenario.u_prev0[i]);
  }
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(written[1].x_prev()[static_cast<std::size_t>(i)], written[0].x()[static_cast<std::size_t>(i)]);
    EXPECT_EQ(written[1].x()[static_cast<std::size_t>(i)], m.x()[i]);
  }
  EXPECT_NE(m.x(), cfg.scenario.x0) << "one Ts was integrated";
}

TEST(PlantModel, RunIdsNameTheUtcTimeThePidAndTheNonce) {
  EXPECT_EQ(loop::new_run_id(0, 42, 7), "run-19700101T000000Z-42-7");
  EXPECT_EQ(loop::new_run_id(1765843200, 1, 9999), "run-20251216T000000Z-1-9999");
}
