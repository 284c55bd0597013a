// loop::BlendScheduler walked through its cases with a fake clock: the commands it produces are
// checked against control::blend computed here on the same inputs.
#include <gtest/gtest.h>

#include "control/blend.hpp"
#include "fakes.hpp"
#include "loop/blend_scheduler.hpp"

namespace loop = tsmpc::loop;
namespace msg = tsmpc::msg;
namespace control = tsmpc::control;
using loop::test::FakeClock;
using loop::test::RecordingReporter;
using namespace std::chrono_literals;
using K = msg::RunEventKind;

namespace {

// u(k-1) as the workers see it, and u(-1): dyadic, so that u_j - du_j gives u(k-1) exactly here.
const std::vector<double> kUPrev{0.25, -0.5, 0.75};
const std::vector<double> kU0{0.125, 0.0, -0.125};
const std::vector<double> kMu{0.4, 0.3, 0.2, 0.1};
msg::Membership mem(uint32_t k) {
  msg::Membership m;
  m.run_id("run-1");
  m.step(k);
  m.mu(kMu);
  return m;
}
std::vector<double> u_of(int region) { return {1.0 * region, 2.0 * region, -0.5 * region}; }
msg::LocalControl local(uint32_t k, int region, const std::string& id = "", int32_t strength = 10) {
  msg::LocalControl l;
  l.run_id("run-1");
  l.step(k);
  l.region(static_cast<uint8_t>(region));
  l.controller_id(id.empty() ? "oa" + std::to_string(region) : id);
  l.u(u_of(region));
  const auto u = u_of(region);
  l.du({u[0] - kUPrev[0], u[1] - kUPrev[1], u[2] - kUPrev[2]});
  l.strength(strength);
  return l;
}

// u(k) of control::blend over the regions in `mask`, the others standing at u(k-1).
std::vector<double> blended(uint8_t mask) {
  using V3 = Eigen::Vector3d;
  std::vector<control::InputVec> u(4);
  for (int j = 0; j < 4; ++j) {
    const auto a = u_of(j + 1);
    u[static_cast<std::size_t>(j)] = (mask >> j) & 1u ? V3(a[0], a[1], a[2]) : V3(kUPrev[0], kUPrev[1], kUPrev[2]);
  }
  const control::Weights mu = Eigen::Vector4d(kMu[0], kMu[1], kMu[2], kMu[3]);
  const auto b = control::blend(mu, u, mask, control::InputVec(V3(kUPrev[0], kUPrev[1], kUPrev[2])));
  return {b.u[0], b.u[1], b.u[2]};
}

struct Fixture {
  explicit Fixture(bool realtime) {
    loop::BlendSettings s;
    s.realtime = realtime;
    s.budget = 6ms;
    s.regions = 4;
    s.u0 = Eigen::Vector3d(kU0[0], kU0[1], kU0[2]);
    sched = std::make_unique<loop::BlendScheduler>(s, rep, [this](const msg::Command& c) { commands.push_back(c); });
  }
  void all_but(uint32_t k, std::initializer_list<int> missing_regions, bool with_mem = true) {
    if (with_mem) sched->on_membership(mem(k), clock.now());
    for (int j = 1; j <= 4; ++j)
      if (std::find(missing_regions.begin(), missing_regions.end(), j) == missing_regions.end())
        sched->on_local(local(k, j), clock.now());
  }
  FakeClock clock;
  RecordingReporter rep;
  std::vector<msg::Command> commands;
  std::unique_ptr<loop::BlendScheduler> sched;
};

}  // namespace

TEST(BlendScheduler, LockstepBlendsEachCompleteStepInOrderAndNeverDrops) {
  Fixture f(false);
  // Step 1's samples arrive before step 0 is complete: nothing is blended out of order.
  f.all_but(1, {});
  f.all_but(0, {4});
  f.sched->blend_ready(f.clock.now());
  EXPECT_TRUE(f.commands.empty());
  f.clock.advance(10s);  // lockstep has no deadline
  f.sched->blend_ready(f.clock.now());
  EXPECT_TRUE(f.commands.empty());
  EXPECT_FALSE(f.sched->next_wake());
  f.sched->on_local(local(0, 4), f.clock.now());
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 2u);
  for (uint32_t k = 0; k < 2; ++k) {
    EXPECT_EQ(f.commands[k].step(), k);
    EXPECT_EQ(f.commands[k].u(), blended(0x0F));
    EXPECT_EQ(f.commands[k].regions_mask(), 0x0F);
    EXPECT_FALSE(f.commands[k].degraded());
    EXPECT_EQ(f.commands[k].run_id(), "run-1");
  }
  EXPECT_EQ(f.sched->last_blended(), 1u);
  EXPECT_EQ(f.sched->open_steps(), 0u);
  EXPECT_EQ(f.sched->counters().published, 2u);
  EXPECT_EQ(f.sched->counters().dropped, 0u);

  // A sample of a blended step, or one far beyond the window, is refused (never acted on).
  f.sched->on_local(local(1, 2), f.clock.now());
  f.sched->on_membership(mem(2 + 64), f.clock.now());
  ASSERT_EQ(f.rep.refusals.size(), 2u);
  EXPECT_EQ(f.rep.refusals[0].reason, "step already blended (last 1)");
  EXPECT_EQ(f.rep.refusals[0].topic, "tsmpc/local_control");
  EXPECT_EQ(f.rep.refusals[1].reason, "step too far ahead of 2");
  EXPECT_EQ(f.rep.refusals[1].topic, "tsmpc/membership");
  EXPECT_EQ(f.sched->counters().late, 0u);
  EXPECT_EQ(f.sched->open_steps(), 0u);
}

TEST(BlendScheduler, EachControllerChangeIsReportedOnceWithTypedFields) {
  Fixture f(false);
  f.all_but(0, {});
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.rep.count(K::EVENT_CONTROLLER_CHANGE), 4);  // the first controller of each region
  const auto& first = f.rep.events[1];
  EXPECT_EQ(first.region(), 2);
  EXPECT_EQ(first.from_controller(), "-");
  EXPECT_EQ(first.to_controller(), "oa2");
  EXPECT_EQ(first.strength(), 10);
  EXPECT_EQ(first.step(), 0u);

  f.sched->on_membership(mem(1), f.clock.now());
  for (int j : {1, 3, 4}) f.sched->on_local(local(1, j), f.clock.now());
  f.sched->on_local(local(1, 2, "oa2-heavy", 20), f.clock.now());
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.rep.count(K::EVENT_CONTROLLER_CHANGE), 5);
  const auto& change = f.rep.events.back();
  EXPECT_EQ(change.step(), 1u);
  EXPECT_EQ(change.region(), 2);
  EXPECT_EQ(change.from_controller(), "oa2");
  EXPECT_EQ(change.to_controller(), "oa2-heavy");
  EXPECT_EQ(change.strength(), 20);
  const auto& used = f.sched->used()[1];
  EXPECT_EQ(used.id, "oa2-heavy");
  EXPECT_EQ(used.previous, "oa2");
  EXPECT_EQ(used.since, 1u);
}

TEST(BlendScheduler, OfTwoLocalControlsOfAStepTheStrongerIsUsed) {
  Fixture f(false);
  f.sched->on_membership(mem(0), f.clock.now());
  auto weak = local(0, 3, "weak", 10);
  weak.u({9, 9, 9});
  f.sched->on_local(weak, f.clock.now());
  f.sched->on_local(local(0, 3, "strong", 20), f.clock.now());
  auto tie = local(0, 3, "tie", 20);
  tie.u({7, 7, 7});
  f.sched->on_local(tie, f.clock.now());  // a tie keeps the first
  for (int j : {1, 2, 4}) f.sched->on_local(local(0, j), f.clock.now());
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 1u);
  EXPECT_EQ(f.commands[0].u(), blended(0x0F));  // region 3's u is u_of(3), the strong one's
  EXPECT_EQ(f.sched->counters().superseded, 2u);
  EXPECT_EQ(f.sched->used()[2].id, "strong");
}

TEST(BlendScheduler, RealtimeBlendsAtTheDeadlineOverTheRegionsThatAnswered) {
  Fixture f(true);
  f.all_but(0, {3, 4});
  f.sched->blend_ready(f.clock.now());
  EXPECT_TRUE(f.commands.empty());
  ASSERT_TRUE(f.sched->next_wake());
  EXPECT_EQ(*f.sched->next_wake(), f.clock.now() + 6ms);  // the budget after step 0's first sample
  f.clock.advance(5ms);
  f.sched->blend_ready(f.clock.now());
  EXPECT_TRUE(f.commands.empty());
  f.clock.advance(1ms);
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 1u);
  EXPECT_TRUE(f.commands[0].degraded());
  EXPECT_EQ(f.commands[0].regions_mask(), 0x03);
  EXPECT_EQ(f.commands[0].u(), blended(0x03));  // renormalised over regions 1 and 2
  ASSERT_EQ(f.rep.count(K::EVENT_DEADLINE_MISS), 1);
  EXPECT_EQ(f.rep.events.back().text(), "blend deadline: missing region3 region4");
  EXPECT_EQ(f.sched->counters().degraded, 1u);
  EXPECT_EQ(f.sched->counters().held, 0u);

  // Region 3 answers after the blend: late, counted and reported, never used.
  f.sched->on_local(local(0, 3), f.clock.now());
  EXPECT_EQ(f.sched->counters().late, 1u);
  EXPECT_EQ(f.rep.count(K::EVENT_LATE_SAMPLE), 1);
  EXPECT_TRUE(f.rep.refusals.empty());
  EXPECT_EQ(f.sched->open_steps(), 0u);
}

TEST(BlendScheduler, RealtimeHoldsTheLastCommandWithoutMembershipsOrAnswers) {
  Fixture f(true);
  // Memberships and no answer before any command: u(-1), the scenario's u0, is held.
  f.all_but(0, {1, 2, 3, 4});
  f.clock.advance(6ms);
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 1u);
  EXPECT_EQ(f.commands[0].u(), kU0);
  EXPECT_TRUE(f.commands[0].degraded());
  EXPECT_EQ(f.commands[0].regions_mask(), 0);
  EXPECT_EQ(f.sched->counters().held, 1u);
  EXPECT_EQ(f.rep.events.back().text(), "blend deadline: missing region1 region2 region3 region4");

  f.all_but(1, {});
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 2u);
  EXPECT_EQ(f.commands[1].u(), blended(0x0F));

  // Memberships, no answer: the last command is held (what the plant holds when none comes).
  f.all_but(2, {1, 2, 3, 4});
  f.clock.advance(6ms);
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 3u);
  EXPECT_EQ(f.commands[2].u(), blended(0x0F));
  EXPECT_EQ(f.sched->counters().held, 2u);

  // An answer and no memberships: nothing to weigh with; u(k-1) = u_j - du_j of the answer.
  f.all_but(3, {2, 3, 4}, /*with_mem=*/false);
  f.clock.advance(6ms);
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 4u);
  EXPECT_EQ(f.commands[3].u(), kUPrev);
  EXPECT_EQ(f.commands[3].regions_mask(), 0);
  EXPECT_EQ(f.sched->counters().held, 3u);
  EXPECT_EQ(f.rep.events.back().text(), "blend deadline: missing memberships region2 region3 region4");
}

TEST(BlendScheduler, RealtimeBlendsAStepAsSoonAsANewerStepOpens) {
  Fixture f(true);
  // Step 0 opens with a local control (no plant state is read): its deadline is the budget after it.
  const auto t0 = f.clock.now();
  f.sched->on_local(local(0, 1), t0);
  ASSERT_TRUE(f.sched->next_wake());
  EXPECT_EQ(*f.sched->next_wake(), t0 + 6ms);
  f.clock.advance(2ms);
  f.sched->on_membership(mem(0), f.clock.now());
  f.sched->on_local(local(0, 2), f.clock.now());
  EXPECT_EQ(*f.sched->next_wake(), t0 + 6ms);  // later samples do not move it
  f.sched->blend_ready(f.clock.now());
  EXPECT_TRUE(f.commands.empty());
  // A sample of step 1: state 1 was published, so step 0's period is over: blended now, degraded.
  f.clock.advance(1ms);
  f.sched->on_local(local(1, 3), f.clock.now());
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 1u);
  EXPECT_EQ(f.commands[0].step(), 0u);
  EXPECT_TRUE(f.commands[0].degraded());
  EXPECT_EQ(f.commands[0].regions_mask(), 0x03);
  EXPECT_EQ(f.commands[0].u(), blended(0x03));
  EXPECT_EQ(f.sched->counters().dropped, 0u);
  EXPECT_EQ(*f.sched->next_wake(), f.clock.now() + 6ms);  // step 1's own deadline
}

TEST(BlendScheduler, RealtimeSampleBeyondTheWindowMovesIt) {
  Fixture f(true);
  f.all_but(0, {});
  f.sched->blend_ready(f.clock.now());
  f.sched->on_local(local(5, 1), f.clock.now());            // buffered: step 5 open
  f.sched->on_membership(mem(1 + 64 + 10), f.clock.now());  // 10 beyond the window of 64 after step 0
  EXPECT_EQ(f.sched->counters().window_moves, 1u);
  EXPECT_EQ(f.sched->counters().dropped, 11u);  // steps 1..11 closed, 12..75 is the window now
  EXPECT_EQ(f.rep.events.back().text(),
            "steps 1..11 dropped: tsmpc/membership of step 75 is beyond the window of 64 steps");
  EXPECT_EQ(f.sched->counters().drops, 1u);
  // Step 5 was closed by the move (below 12); step 75 waits for its deadline.
  f.sched->blend_ready(f.clock.now());
  EXPECT_EQ(f.sched->open_steps(), 1u);
  ASSERT_EQ(f.commands.size(), 1u);
  f.clock.advance(6ms);
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 2u);
  EXPECT_EQ(f.commands[1].step(), 75u);
  EXPECT_EQ(f.commands[1].u(), blended(0x0F)) << "no answer for step 75: the last command is held";
}

TEST(BlendScheduler, LockstepAsksTheStandbysOfARegionWhoseOwnerWasLost) {
  Fixture f(false);
  f.all_but(0, {});
  f.sched->blend_ready(f.clock.now());
  f.sched->on_retiring("oa4");  // region 4's owner handed over: its successor answers unasked
  f.all_but(1, {2, 4});
  f.sched->on_writer_lost("guid-oa2", f.clock.now());
  // No recorder runs: nothing else must release the lost writer, the first round is due at once.
  ASSERT_TRUE(f.sched->next_wake());
  EXPECT_EQ(*f.sched->next_wake(), f.clock.now());
  auto rs = f.sched->due_resends(f.clock.now());
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].kind(), msg::AdminKind::ADMIN_RESEND);
  EXPECT_EQ(rs[0].step(), 1u);
  EXPECT_EQ(rs[0].region(), 2);
  EXPECT_EQ(rs[0].sender(), "blender");
  EXPECT_EQ(rs[0].request_id(), "blender-1");
  ASSERT_FALSE(f.rep.logs.empty());
  EXPECT_NE(f.rep.logs.back().find("region 2 lost its controller oa2"), std::string::npos) << f.rep.logs.back();
  EXPECT_TRUE(f.sched->due_resends(f.clock.now()).empty());  // one round per interval
  // Rounds go on while the region stays silent, at most max_resend_rounds (50) in all.
  int rounds = 1;
  for (int i = 0; i < 100; ++i) {
    f.clock.advance(200ms);
    rounds += !f.sched->due_resends(f.clock.now()).empty();
  }
  EXPECT_EQ(rounds, 50);
  EXPECT_EQ(f.sched->counters().resend_requests, 50u);
  // The answer comes: the step is blended.
  f.sched->on_local(local(1, 2), f.clock.now());
  f.sched->on_local(local(1, 4, "oa4-new", 20), f.clock.now());
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 2u);
  EXPECT_FALSE(f.commands[1].degraded());
}

// With a recorder, the first round waits until it reported releasing the lost writer: its
// EXCLUSIVE reader drops the standby's answer until its own history released the dead owner.
TEST(BlendScheduler, LockstepResendWaitsForTheRecordersReleaseOfTheLostWriter) {
  Fixture f(false);
  f.all_but(0, {});
  f.sched->blend_ready(f.clock.now());
  f.all_but(1, {2});
  f.sched->on_released(true, {});
  f.sched->on_writer_lost("guid-oa2", f.clock.now());
  f.sched->on_released(true, {"guid-other"});  // another writer's release changes nothing
  EXPECT_TRUE(f.sched->due_resends(f.clock.now()).empty());
  ASSERT_TRUE(f.sched->next_wake());
  EXPECT_EQ(*f.sched->next_wake(), f.clock.now() + 2s) << "woken by the release, or at the timeout";
  f.clock.advance(700ms);
  EXPECT_TRUE(f.sched->due_resends(f.clock.now()).empty());
  f.sched->on_released(true, {"guid-other", "guid-oa2"});
  ASSERT_TRUE(f.sched->next_wake());
  EXPECT_LE(*f.sched->next_wake(), f.clock.now()) << "released: due now";
  const auto rs = f.sched->due_resends(f.clock.now());
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].region(), 2);
  EXPECT_EQ(rs[0].step(), 1u);
  for (const auto& l : f.rep.logs) EXPECT_EQ(l.find("resending anyway"), std::string::npos) << l;
  // The next round follows the interval, as without a recorder.
  EXPECT_TRUE(f.sched->due_resends(f.clock.now() + 199ms).empty());
  EXPECT_EQ(f.sched->due_resends(f.clock.now() + 200ms).size(), 1u);
}

// A recorder that never reports the release (its event lost, or it reported another writer of
// the same loss): the blender resends after release_timeout, and says so.
TEST(BlendScheduler, LockstepResendsAfterTheReleaseTimeoutWhenTheRecorderNeverReports) {
  Fixture f(false);
  f.all_but(0, {});
  f.sched->blend_ready(f.clock.now());
  f.all_but(1, {3});
  f.sched->on_released(true, {});
  f.sched->on_writer_lost("guid-oa3", f.clock.now());
  f.clock.advance(1999ms);
  EXPECT_TRUE(f.sched->due_resends(f.clock.now()).empty());
  f.clock.advance(1ms);
  const auto rs = f.sched->due_resends(f.clock.now());
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].region(), 3);
  bool warned = false;
  for (const auto& l : f.rep.logs)
    warned |= l.find("reported no release of the lost local-control writer(s) guid-oa3 within 2000 ms") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(BlendScheduler, RealtimeNeverAsksForResends) {
  Fixture f(true);
  f.all_but(0, {2});
  f.sched->on_writer_lost("guid-oa2", f.clock.now());
  f.clock.advance(1s);
  EXPECT_TRUE(f.sched->due_resends(f.clock.now()).empty());
}

TEST(BlendScheduler, DuplicateMembershipsAreRefused) {
  Fixture f(false);
  f.sched->on_membership(mem(0), f.clock.now());
  auto other = mem(0);
  other.mu({1, 0, 0, 0});
  f.sched->on_membership(other, f.clock.now());
  ASSERT_EQ(f.rep.refusals.size(), 1u);
  EXPECT_EQ(f.rep.refusals[0].reason, "duplicate memberships");
  f.all_but(0, {}, /*with_mem=*/false);
  f.sched->blend_ready(f.clock.now());
  ASSERT_EQ(f.commands.size(), 1u);
  EXPECT_EQ(f.commands[0].u(), blended(0x0F));  // the first memberships were used
}

TEST(BlendScheduler, StatusIsAnsweredWithTheControllerInUsePerRegion) {
  Fixture f(false);
  msg::AdminRequest status;
  status.kind(msg::AdminKind::ADMIN_STATUS);
  status.request_id("tool-7");
  status.region(0);
  auto before = f.sched->owners(status);
  ASSERT_EQ(before.size(), 4u);
  EXPECT_FALSE(before[0].answered());
  EXPECT_EQ(before[0].controller_id(), "");
  f.all_but(0, {});
  f.sched->blend_ready(f.clock.now());
  f.all_but(1, {3});
  f.sched->on_local(local(1, 3, "oa3-b", 20), f.clock.now());
  f.sched->blend_ready(f.clock.now());
  status.region(3);
  const auto r = f.sched->owners(status);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].kind(), msg::AdminKind::ADMIN_OWNER);
  EXPECT_EQ(r[0].request_id(), "tool-7");
  EXPECT_EQ(r[0].region(), 3);
  EXPECT_EQ(r[0].controller_id(), "oa3-b");
  EXPECT_EQ(r[0].peer(), "oa3");
  EXPECT_EQ(r[0].strength(), 20);
  EXPECT_EQ(r[0].step(), 1u);
  EXPECT_TRUE(r[0].answered());
  EXPECT_EQ(r[0].last_step(), 1u);
  status.kind(msg::AdminKind::ADMIN_RESEND);
  EXPECT_TRUE(f.sched->owners(status).empty());  // only STATUS is answered
}
