// The loop classes' per-step paths allocate nothing (their headers say which methods run there):
// each case walks many steps on the on-time path, its inputs built before counting, and counts
// the heap allocations (tests/support/allocation_counter.hpp) of the per-step calls.
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "allocation_counter.hpp"
#include "control/config.hpp"
#include "control/mpc.hpp"
#include "fakes.hpp"
#include "loop/blend_scheduler.hpp"
#include "loop/handover.hpp"
#include "loop/plant_model.hpp"
#include "loop/premise_watch.hpp"
#include "loop/step_clock.hpp"
#include "loop/worker_mpc.hpp"

namespace loop = tsmpc::loop;
namespace msg = tsmpc::msg;
namespace control = tsmpc::control;
using tsmpc::test::AllocationCount;
using namespace std::chrono_literals;

namespace no_alloc {

constexpr uint32_t kSteps = 200;

control::SystemConfig paper_step() {
  return control::load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
}

// A plant that only counts what it is told (no storage that could grow).
class CountingPlant : public loop::StepClock::Plant {
 public:
  void publish(uint32_t k) override { last_published = k; }
  void apply(const control::InputVec& u) override { applied_sum += u[0]; }
  uint32_t last_published = 0;
  double applied_sum = 0;
};

std::vector<msg::Command> commands(uint32_t n) {
  std::vector<msg::Command> cs(n);
  for (uint32_t k = 0; k < n; ++k) {
    cs[k].run_id("run-20261221T000000Z-1234-56789");
    cs[k].step(k);
    cs[k].u({0.01 * k, 0.0, 0.0});
  }
  return cs;
}

msg::PlantState plant_state(const control::SystemConfig& cfg, uint32_t k) {
  return tsmpc::loop::test::scenario_state(cfg, k, "run-20261221T000000Z-1234-56789");  // a run id of the real length
}

}  // namespace no_alloc

TEST(NoAllocation, StepClockLockstep) {
  no_alloc::CountingPlant plant;
  loop::test::RecordingReporter rep;
  loop::StepClock clock({false, no_alloc::kSteps, "run-20261221T000000Z-1234-56789", {}, 2.0, control::InputVec::Zero(3)},
                        plant, rep);
  const auto cs = no_alloc::commands(no_alloc::kSteps);
  const loop::test::FakeClock t;
  clock.start(t.now());
  bool ended = false;
  AllocationCount count;
  for (uint32_t k = 0; k < no_alloc::kSteps; ++k) {
    clock.command(cs[k]);
    ended = clock.lockstep_step(t.now());
    if (clock.running()) (void)clock.lockstep_due(t.now());
  }
  EXPECT_EQ(count.stop(), 0);
  EXPECT_TRUE(ended);
  EXPECT_EQ(clock.counts().on_time, no_alloc::kSteps);
  EXPECT_TRUE(rep.events.empty() && rep.refusals.empty());
}

TEST(NoAllocation, StepClockRealtime) {
  no_alloc::CountingPlant plant;
  loop::test::RecordingReporter rep;
  loop::StepClock clock({true, no_alloc::kSteps, "run-20261221T000000Z-1234-56789", 10ms, 2.0, control::InputVec::Zero(3)},
                        plant, rep);
  const auto cs = no_alloc::commands(no_alloc::kSteps);
  loop::test::FakeClock t;
  clock.start(t.now());
  AllocationCount count;
  for (uint32_t k = 0; clock.running(); ++k) {
    clock.realtime_tick(*clock.realtime_due());  // publishes state k at its tick
    t.advance(3ms);
    clock.command(cs[k]);
    clock.realtime_command();
    (void)clock.realtime_due();
  }
  EXPECT_EQ(count.stop(), 0);
  EXPECT_EQ(clock.counts().on_time, no_alloc::kSteps);
  EXPECT_EQ(clock.counts().missed, 0u);
  EXPECT_EQ(plant.last_published, no_alloc::kSteps - 1);
}

TEST(NoAllocation, PlantModelPublishesAndIntegrates) {
  const control::SystemConfig cfg = no_alloc::paper_step();
  uint32_t written = 0;
  loop::PlantModel m(cfg, "run-20261221T000000Z-1234-56789", [&](const msg::PlantState& s) { written = s.step(); });
  const control::InputVec u = cfg.scenario.u_prev0;
  m.publish(0);
  AllocationCount count;
  for (uint32_t k = 1; k <= 50; ++k) {
    m.apply(u);
    m.publish(k);
  }
  EXPECT_EQ(count.stop(), 0);
  EXPECT_EQ(written, 50u);
}

TEST(NoAllocation, WorkerMpcAnswersAState) {
  const control::SystemConfig cfg = no_alloc::paper_step();
  control::LocalMpc mpc(control::make_local_problem(cfg, cfg.tuning.regions[1]), cfg.qp);
  mpc.activate();
  loop::WorkerMpc worker(mpc, 2, "oa2-primary", 10);
  loop::test::RecordingReporter rep;
  std::vector<msg::PlantState> states;
  for (uint32_t k = 0; k < 50; ++k) states.push_back(no_alloc::plant_state(cfg, k));
  (void)worker.answer(states[0], rep);  // the first solve sets up the warm start
  AllocationCount count;
  for (uint32_t k = 1; k < 50; ++k) (void)worker.answer(states[k], rep);
  EXPECT_EQ(count.stop(), 0);
  EXPECT_EQ(worker.failed(), 0u);
  EXPECT_TRUE(rep.events.empty());
}

TEST(NoAllocation, HandoverAnswersEveryStateOfAnActiveWorker) {
  for (const bool realtime : {false, true}) {
    loop::Handover::Config cfg;
    cfg.controller.region(2);
    cfg.controller.controller_id("oa2-primary");
    cfg.controller.strength(10);
    cfg.source = "mpc-worker-2";
    cfg.realtime = realtime;
    uint32_t answered = 0;
    msg::LocalControl a = loop::test::zero_local();
    loop::Handover::Outputs io{[&](const msg::PlantState& s) -> const msg::LocalControl& {
                                 ++answered;
                                 a.step(s.step());
                                 return a;
                               },
                               [](const msg::LocalControl&) {}, [](const msg::AdminRequest&) {},
                               [](const msg::AdminReply&) {}};
    loop::test::RecordingReporter rep;
    loop::Handover ho(cfg, io, rep);
    const loop::test::FakeClock t;
    std::vector<msg::PlantState> states(no_alloc::kSteps);
    for (uint32_t k = 0; k < no_alloc::kSteps; ++k) states[k].step(k);
    AllocationCount count;
    for (const auto& s : states) {  // more steps than the answers kept for RESEND (keep = 64)
      ho.state(s);
      ho.end_of_batch(t.now());
    }
    EXPECT_EQ(count.stop(), 0) << (realtime ? "realtime" : "lockstep");
    EXPECT_EQ(answered, no_alloc::kSteps);
    EXPECT_EQ(ho.last_answered(), no_alloc::kSteps - 1);
  }
}

TEST(NoAllocation, BlendSchedulerBlendsEachCompleteStep) {
  for (const bool realtime : {false, true}) {
    loop::BlendSettings s;
    s.realtime = realtime;
    s.budget = 6ms;
    s.regions = 4;
    s.u0 = control::InputVec::Zero(3);
    loop::test::RecordingReporter rep;
    msg::Command last;
    uint64_t published = 0;
    loop::BlendScheduler sched(s, rep, [&](const msg::Command& c) {
      last = c;
      ++published;
    });
    std::vector<msg::Membership> mems(no_alloc::kSteps);
    std::vector<std::array<msg::LocalControl, 4>> locals(no_alloc::kSteps);
    for (uint32_t k = 0; k < no_alloc::kSteps; ++k) {
      mems[k].run_id("run-20261221T000000Z-1234-56789");
      mems[k].step(k);
      mems[k].mu({0.4, 0.3, 0.2, 0.1});
      for (int j = 0; j < 4; ++j) {
        auto& l = locals[k][static_cast<std::size_t>(j)];
        l.run_id("run-20261221T000000Z-1234-56789");
        l.step(k);
        l.region(static_cast<uint8_t>(j + 1));
        l.controller_id("oa" + std::to_string(j + 1) + "-primary-controller");
        l.u({0.1 * j, 0.0, 0.0});
        l.du({0.01, 0.0, 0.0});
      }
    }
    // Step 0 names the controllers (controller_change events, which allocate); every later step
    // takes the per-step path.
    loop::test::FakeClock t;
    auto step = [&](uint32_t k) {
      sched.on_membership(mems[k], t.now());
      for (const auto& l : locals[k]) sched.on_local(l, t.now());
      sched.blend_ready(t.now());
      (void)sched.next_wake();
      t.advance(10ms);
    };
    step(0);
    AllocationCount count;
    for (uint32_t k = 1; k < no_alloc::kSteps; ++k) step(k);
    EXPECT_EQ(count.stop(), 0) << (realtime ? "realtime" : "lockstep");
    EXPECT_EQ(published, no_alloc::kSteps);
    EXPECT_EQ(last.step(), no_alloc::kSteps - 1);
    EXPECT_FALSE(last.degraded());
    EXPECT_EQ(sched.counters().degraded, 0u);
  }
}

TEST(NoAllocation, BlendSchedulerRealtimeStepOpenedByALocalControl) {
  // Realtime, the local controls first: the step opens with its deadline, the memberships complete
  // it. (A step blended at its deadline misses a sample: it is degraded and reported, which
  // allocates.)
  loop::BlendSettings s;
  s.realtime = true;
  s.budget = 6ms;
  s.regions = 4;
  s.u0 = control::InputVec::Zero(3);
  loop::test::RecordingReporter rep;
  uint64_t published = 0;
  loop::BlendScheduler sched(s, rep, [&](const msg::Command&) { ++published; });
  std::vector<msg::Membership> mems(no_alloc::kSteps);
  std::vector<std::array<msg::LocalControl, 4>> locals(no_alloc::kSteps);
  for (uint32_t k = 0; k < no_alloc::kSteps; ++k) {
    mems[k].step(k);
    mems[k].mu({0.25, 0.25, 0.25, 0.25});
    for (int j = 0; j < 4; ++j) {
      locals[k][static_cast<std::size_t>(j)].step(k);
      locals[k][static_cast<std::size_t>(j)].region(static_cast<uint8_t>(j + 1));
      locals[k][static_cast<std::size_t>(j)].controller_id("oa" + std::to_string(j + 1));
      locals[k][static_cast<std::size_t>(j)].u({0.1 * j, 0.0, 0.0});
      locals[k][static_cast<std::size_t>(j)].du({0.01, 0.0, 0.0});
    }
  }
  loop::test::FakeClock t;
  auto step = [&](uint32_t k) {
    for (const auto& l : locals[k]) sched.on_local(l, t.now());
    sched.blend_ready(t.now());  // not complete yet, deadline not passed
    t.advance(2ms);
    sched.on_membership(mems[k], t.now());
    sched.blend_ready(t.now());
    (void)sched.next_wake();
    t.advance(8ms);
  };
  step(0);
  AllocationCount count;
  for (uint32_t k = 1; k < no_alloc::kSteps; ++k) step(k);
  EXPECT_EQ(count.stop(), 0);
  EXPECT_EQ(published, no_alloc::kSteps);
  EXPECT_EQ(sched.open_steps(), 0u);
}

TEST(NoAllocation, PremiseWatchWithinTheBounds) {
  loop::PremiseWatch w;
  loop::test::RecordingReporter rep;
  const control::PremiseVec theta = Eigen::Vector2d(0.1, 0.2);
  AllocationCount count;
  for (uint32_t k = 0; k < no_alloc::kSteps; ++k) w.observe(k, false, theta, rep);
  EXPECT_EQ(count.stop(), 0);
  EXPECT_TRUE(rep.events.empty());
}

TEST(NoAllocation, TheCounterSeesAllocations) {
  AllocationCount count;
  std::vector<double> v(1000, 1.0);  // operator new
  const Eigen::VectorXd e = Eigen::VectorXd::Ones(100);  // Eigen's malloc
  EXPECT_GE(count.stop(), 2);
  EXPECT_GT(v[0] + e.sum(), 0.0);
}
