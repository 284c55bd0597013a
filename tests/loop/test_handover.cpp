// tsmpc::loop::Handover: the mpc-worker's handover state machine, walked through with a fake
// clock and recorded outputs (no DDS, no processes).
#include <gtest/gtest.h>

#include "fakes.hpp"
#include "loop/handover.hpp"

namespace loop = tsmpc::loop;
namespace msg = tsmpc::msg;
using loop::Handover;
using loop::test::FakeClock;
using loop::test::RecordingReporter;
using namespace std::chrono_literals;

namespace {

msg::PlantState state(uint32_t k) {
  msg::PlantState s;
  s.run_id("run-1");
  s.step(k);
  return s;
}

msg::RunEvent change(uint8_t region, const std::string& to, const std::string& source = "blender") {
  msg::RunEvent e;
  e.kind(msg::RunEventKind::EVENT_CONTROLLER_CHANGE);
  e.source(source);
  e.region(region);
  e.to_controller(to);
  return e;
}

msg::AdminRequest request(const std::string& id, msg::AdminKind kind, const std::string& sender, int32_t strength = 0,
                          uint32_t step = 0, uint8_t region = 2, const std::string& target = "") {
  msg::AdminRequest rq;
  rq.request_id(id);
  rq.kind(kind);
  rq.sender(sender);
  rq.strength(strength);
  rq.step(step);
  rq.region(region);
  rq.target(target);
  return rq;
}

msg::AdminReply grant(const std::string& from, const std::string& to, uint32_t step) {
  msg::AdminReply r;
  r.kind(msg::AdminKind::ADMIN_GRANT);
  r.controller_id(from);
  r.peer(to);
  r.step(step);
  return r;
}

// One worker of region 2 with everything it writes recorded.
struct Worker {
  explicit Worker(const std::string& id, int32_t strength = 10, bool takeover = false, bool realtime = false) {
    Handover::Config cfg;
    cfg.controller.region(2);
    cfg.controller.controller_id(id);
    cfg.controller.strength(strength);
    cfg.controller.method(msg::Method::METHOD_ANALYTICAL);
    cfg.controller.nc(5);
    cfg.controller.np(29);
    cfg.controller.lambda(std::vector<double>{1.0, 2.0});
    cfg.controller.tuning_file("tuning.yaml");
    cfg.source = "mpc-worker-2";
    cfg.realtime = realtime;
    cfg.takeover = takeover;
    cfg.takeover_timeout_s = 5.0;
    cfg.exit_on_stop = true;
    cfg.keep = 4;
    Handover::Outputs io{[this](const msg::PlantState& s) -> const msg::LocalControl& {
                           answer.step(s.step());
                           answer.u({static_cast<double>(s.step()), 0.0, 0.0});
                           answered.push_back(s.step());
                           return answer;  // as WorkerMpc: its own sample, rewritten per state
                         },
                         [this](const msg::LocalControl& a) { rewritten.push_back(a.step()); },
                         [this](const msg::AdminRequest& rq) { requests.push_back(rq); },
                         [this](const msg::AdminReply& r) { replies.push_back(r); }};
    ho = std::make_unique<Handover>(cfg, io, rep);
  }
  // One delivery of states (a receive-thread wake-up).
  bool batch(std::initializer_list<uint32_t> steps) {
    for (uint32_t k : steps) {
      if (ho->retired()) break;  // the worker stops taking states once retired
      ho->state(state(k));
    }
    return ho->end_of_batch(clock.now());
  }
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  FakeClock clock;
  RecordingReporter rep;
  msg::LocalControl answer;
  std::vector<uint32_t> answered, rewritten;
  std::vector<msg::AdminRequest> requests;
  std::vector<msg::AdminReply> replies;
  std::unique_ptr<Handover> ho;
};

}  // namespace

TEST(Handover, AnActiveWorkerAnswersEveryStateInLockstep) {
  Worker w("oa2-primary");
  EXPECT_EQ(w.ho->role(), Handover::Role::active);
  EXPECT_EQ(w.ho->role_name(), "ready");  // nobody named an owner yet
  EXPECT_FALSE(w.batch({0, 1}));
  EXPECT_FALSE(w.batch({2}));
  EXPECT_EQ(w.answered, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(w.ho->last_answered(), 2u);
  EXPECT_FALSE(w.ho->finished());
  EXPECT_TRUE(w.requests.empty());
  EXPECT_EQ(w.ho->skipped(), 0u);
}

TEST(Handover, RealtimeAnswersOnlyTheNewestStateOfADelivery) {
  Worker w("oa2-primary", 10, false, true);
  w.batch({0});
  w.batch({1, 2, 3});  // 1 and 2: their periods are over
  EXPECT_EQ(w.answered, (std::vector<uint32_t>{0, 3}));
  EXPECT_EQ(w.ho->skipped(), 2u);
}

TEST(Handover, TheOwnerIsLearnedFromTheBlendersControllerChange) {
  Worker w("oa2-primary");
  w.ho->event(change(2, "oa2-primary", "estimator"));  // only the blender names owners
  w.ho->event(change(3, "oa3-primary"));              // another region
  EXPECT_EQ(w.ho->owner(), "");
  w.ho->event(change(2, "oa2-primary"));
  EXPECT_EQ(w.ho->owner(), "oa2-primary");
  EXPECT_EQ(w.ho->role_name(), "active");
  w.ho->event(change(2, "oa2-standby"));
  EXPECT_EQ(w.ho->role_name(), "standby");
}

TEST(Handover, TheOwnerGrantsAStrongerJoinerAndRetiresAtItsFirstStep) {
  Worker w("oa2-primary");
  w.ho->event(change(2, "oa2-primary"));
  w.batch({0, 1, 2, 3});
  // The joiner holds states from step 3: s = max(last answer + 2, 3) = 5.
  w.ho->request(request("oa2-heavy-handover", msg::AdminKind::ADMIN_HANDOVER, "oa2-heavy", 20, 3));
  ASSERT_EQ(w.replies.size(), 1u);
  const msg::AdminReply& g = w.replies[0];
  EXPECT_EQ(g.kind(), msg::AdminKind::ADMIN_GRANT);
  EXPECT_EQ(g.request_id(), "oa2-heavy-handover");
  EXPECT_EQ(g.peer(), "oa2-heavy");
  EXPECT_EQ(g.step(), 5u);
  EXPECT_EQ(g.role(), "retiring");
  EXPECT_TRUE(g.answered());
  EXPECT_EQ(g.last_step(), 3u);
  EXPECT_EQ(g.controller_id(), "oa2-primary");
  EXPECT_EQ(g.source(), "mpc-worker-2");
  EXPECT_EQ(g.strength(), 10);
  EXPECT_EQ(g.nc(), 5);
  EXPECT_EQ(g.np(), 29);
  EXPECT_EQ(g.text(), "tuning.yaml");
  EXPECT_FALSE(w.ho->retired());

  EXPECT_FALSE(w.batch({4}));  // still the old owner's step
  EXPECT_TRUE(w.batch({5, 6}));  // the successor's first step: retire, wake the control thread
  EXPECT_EQ(w.answered, (std::vector<uint32_t>{0, 1, 2, 3, 4}));
  EXPECT_TRUE(w.ho->retired());
  EXPECT_TRUE(w.ho->finished());

  w.ho->send_retired();
  ASSERT_EQ(w.replies.size(), 2u);
  EXPECT_EQ(w.replies[1].kind(), msg::AdminKind::ADMIN_RETIRED);
  EXPECT_EQ(w.replies[1].request_id(), "");
  EXPECT_EQ(w.replies[1].last_step(), 4u);
  EXPECT_EQ(w.replies[1].step(), 5u);
  EXPECT_EQ(w.replies[1].peer(), "oa2-heavy");
  EXPECT_EQ(w.rep.logs.back(), "info region 2: retired after step 4, successor oa2-heavy");
}

TEST(Handover, TheGrantIsNeverBeforeTheFirstStateTheJoinerHolds) {
  Worker w("oa2-primary");
  w.ho->event(change(2, "oa2-primary"));
  w.batch({0, 1});
  w.ho->request(request("j-handover", msg::AdminKind::ADMIN_HANDOVER, "j", 20, 9));
  ASSERT_EQ(w.replies.size(), 1u);
  EXPECT_EQ(w.replies[0].step(), 9u);  // max(1 + 2, 9)
}

TEST(Handover, AWorkerThatAlreadySawTheGrantedStepRetiresAtOnce) {
  // Granted from step 10, it has seen states up to 9 and answered none of them when a stronger
  // joiner holding states from step 7 asks: it grants 7 and is done at once.
  Worker w("oa2-heavy", 20, true);
  w.batch({5, 6, 7, 8, 9});
  w.ho->reply(grant("oa2-primary", "oa2-heavy", 10));
  EXPECT_TRUE(w.answered.empty());
  w.ho->request(request("x-handover", msg::AdminKind::ADMIN_HANDOVER, "oa2-heavier", 30, 7));
  ASSERT_EQ(w.replies.size(), 1u);
  EXPECT_EQ(w.replies[0].kind(), msg::AdminKind::ADMIN_GRANT);
  EXPECT_EQ(w.replies[0].step(), 7u);
  EXPECT_TRUE(w.ho->retired());
  EXPECT_TRUE(w.answered.empty());
}

TEST(Handover, BeforeTheRunTheFirstWorkerGrantsFromStepZero) {
  Worker w("oa2-primary");  // no owner named, nothing answered
  w.ho->request(request("j-handover", msg::AdminKind::ADMIN_HANDOVER, "j", 20, 0));
  ASSERT_EQ(w.replies.size(), 1u);
  EXPECT_EQ(w.replies[0].kind(), msg::AdminKind::ADMIN_GRANT);
  EXPECT_EQ(w.replies[0].step(), 0u);
  EXPECT_FALSE(w.replies[0].answered());
  EXPECT_TRUE(w.batch({0}));  // retires on the first state
  EXPECT_TRUE(w.answered.empty());
}

TEST(Handover, OnlyTheOwnerGrantsAndOnlyToAStrongerJoiner) {
  Worker owner("oa2-primary");
  owner.ho->event(change(2, "oa2-primary"));
  owner.batch({0});
  owner.ho->request(request("weak-handover", msg::AdminKind::ADMIN_HANDOVER, "weak", 10, 1));  // equal strength
  EXPECT_TRUE(owner.replies.empty());
  EXPECT_EQ(owner.rep.logs.back(),
            "info handover request from weak (strength 10) ignored: active oa2-primary strength 10");

  Worker standby("oa2-standby", 5);
  standby.ho->event(change(2, "oa2-primary"));
  standby.batch({0});
  standby.ho->request(request("j-handover", msg::AdminKind::ADMIN_HANDOVER, "j", 20, 1));
  EXPECT_TRUE(standby.replies.empty());
  EXPECT_EQ(standby.ho->role(), Handover::Role::active);
  EXPECT_FALSE(standby.ho->retire_at());

  // A worker that answered before anyone named an owner is not the owner either.
  Worker early("oa2-early");
  early.batch({0});
  early.ho->request(request("j-handover", msg::AdminKind::ADMIN_HANDOVER, "j", 20, 1));
  EXPECT_TRUE(early.replies.empty());
}

TEST(Handover, AJoinerHoldsStatesAsksOnceAndAnswersFromTheGrantedStep) {
  Worker j("oa2-heavy", 20, true);
  EXPECT_EQ(j.ho->role_name(), "joining");
  EXPECT_FALSE(j.ho->deadline());
  EXPECT_FALSE(j.batch({}));  // nothing held yet: no request
  EXPECT_TRUE(j.requests.empty());
  EXPECT_TRUE(j.batch({3, 4}));  // holds 3: asks, wakes the control thread
  ASSERT_EQ(j.requests.size(), 1u);
  const msg::AdminRequest& rq = j.requests[0];
  EXPECT_EQ(rq.request_id(), "oa2-heavy-handover");
  EXPECT_EQ(rq.kind(), msg::AdminKind::ADMIN_HANDOVER);
  EXPECT_EQ(rq.region(), 2);
  EXPECT_EQ(rq.sender(), "oa2-heavy");
  EXPECT_EQ(rq.strength(), 20);
  EXPECT_EQ(rq.step(), 3u);
  ASSERT_TRUE(j.ho->deadline());
  EXPECT_EQ(*j.ho->deadline(), j.clock.now() + 5s);
  EXPECT_FALSE(j.batch({5}));
  EXPECT_EQ(j.requests.size(), 1u) << "asked once";
  EXPECT_TRUE(j.answered.empty()) << "nothing answered before the grant";

  j.ho->reply(grant("oa2-primary", "someone-else", 4));  // not ours
  j.ho->reply(msg::AdminReply{});                       // not a grant
  EXPECT_EQ(j.ho->role(), Handover::Role::joining);
  j.ho->reply(grant("oa2-primary", "oa2-heavy", 5));
  EXPECT_EQ(j.ho->role(), Handover::Role::active);
  EXPECT_EQ(j.ho->answer_from(), 5u);
  EXPECT_FALSE(j.ho->deadline());
  EXPECT_EQ(j.answered, (std::vector<uint32_t>{5})) << "the held states from s on";
  EXPECT_EQ(j.rep.logs.back(), "info region 2: answering from step 5 (granted by oa2-primary)");
  j.ho->reply(grant("oa2-primary", "oa2-heavy", 9));  // a second grant changes nothing
  EXPECT_EQ(j.ho->answer_from(), 5u);
  j.batch({6, 7});
  EXPECT_EQ(j.answered, (std::vector<uint32_t>{5, 6, 7}));
}

TEST(Handover, AJoinerWithoutAGrantTakesOverAloneAfterTheTimeout) {
  Worker j("oa2-heavy", 20, true);
  j.batch({10, 11});
  j.clock.advance(4900ms);
  j.ho->tick(j.clock.now());
  EXPECT_EQ(j.ho->role(), Handover::Role::joining);
  j.batch({12});
  j.clock.advance(100ms);
  j.ho->tick(j.clock.now());
  EXPECT_EQ(j.ho->role(), Handover::Role::active);
  EXPECT_EQ(j.ho->answer_from(), 12u) << "from the newest state held";
  EXPECT_EQ(j.answered, (std::vector<uint32_t>{12}));
  ASSERT_GE(j.rep.logs.size(), 2u);
  EXPECT_EQ(j.rep.logs[j.rep.logs.size() - 2],
            "warn region 2: no grant within 5 s (no live owner?): taking over alone from step 12");
  j.batch({13});
  EXPECT_EQ(j.answered, (std::vector<uint32_t>{12, 13}));
}

TEST(Handover, AJoinerHoldsOnlyTheLastKeptStates) {
  Worker j("oa2-heavy", 20, true);  // keep = 4
  for (uint32_t k = 0; k < 10; ++k) j.batch({k});
  EXPECT_EQ(j.ho->held(), 4u);
  EXPECT_EQ(j.requests.at(0).step(), 0u);
  j.ho->reply(grant("oa2-primary", "oa2-heavy", 0));
  EXPECT_EQ(j.answered, (std::vector<uint32_t>{6, 7, 8, 9}));
}

TEST(Handover, AStandbyWritesItsKeptAnswerAgainOnResend) {
  Worker s("oa2-standby", 5);
  s.ho->event(change(2, "oa2-primary"));
  s.batch({0, 1, 2, 3, 4, 5});  // keeps 2..5
  s.ho->request(request("blender-7", msg::AdminKind::ADMIN_RESEND, "blender", 0, 4, 0));
  EXPECT_EQ(s.rewritten, (std::vector<uint32_t>{4}));
  EXPECT_EQ(s.ho->resent(), 1u);
  EXPECT_EQ(s.rep.logs.back(), "info region 2: step 4 written again (blender's request blender-7)");
  s.ho->request(request("blender-7", msg::AdminKind::ADMIN_RESEND, "blender", 0, 4, 0));  // delivered again
  EXPECT_EQ(s.ho->resent(), 1u) << "a request acts once";
  s.ho->request(request("blender-8", msg::AdminKind::ADMIN_RESEND, "blender", 0, 1, 0));  // no longer kept
  EXPECT_EQ(s.ho->resent(), 1u);

  // The owner's sample was delivered already: the owner never writes it again.
  s.ho->event(change(2, "oa2-standby"));
  s.ho->request(request("blender-9", msg::AdminKind::ADMIN_RESEND, "blender", 0, 5, 0));
  EXPECT_EQ(s.ho->resent(), 1u);
}

TEST(Handover, RequestsForOthersOrFromItselfAreIgnoredAndEachIdActsOnce) {
  Worker w("oa2-primary");
  w.batch({0});
  w.ho->request(request("q1", msg::AdminKind::ADMIN_STATUS, "tsmpcctl-1"));
  w.ho->request(request("q1", msg::AdminKind::ADMIN_STATUS, "tsmpcctl-1"));  // duplicate
  w.ho->request(request("q2", msg::AdminKind::ADMIN_STATUS, "tsmpcctl-1", 0, 0, 3));  // region 3
  w.ho->request(request("q3", msg::AdminKind::ADMIN_STATUS, "tsmpcctl-1", 0, 0, 2, "oa2-other"));
  w.ho->request(request("q4", msg::AdminKind::ADMIN_STATUS, "oa2-primary"));  // its own
  ASSERT_EQ(w.replies.size(), 1u);
  EXPECT_EQ(w.replies[0].request_id(), "q1");
  EXPECT_EQ(w.replies[0].kind(), msg::AdminKind::ADMIN_STATUS);
  EXPECT_EQ(w.replies[0].role(), "ready");
  EXPECT_TRUE(w.replies[0].answered());
  EXPECT_EQ(w.replies[0].last_step(), 0u);
  w.ho->request(request("q5", msg::AdminKind::ADMIN_STATUS, "tsmpcctl-1", 0, 0, 0));  // every region
  w.ho->request(request("q6", msg::AdminKind::ADMIN_STATUS, "tsmpcctl-1", 0, 0, 2, "oa2-primary"));
  EXPECT_EQ(w.replies.size(), 3u);
}

TEST(Handover, RetireOnlyWhenNamed) {
  Worker w("oa2-primary");
  w.batch({0, 1});
  w.ho->request(request("r1", msg::AdminKind::ADMIN_RETIRE, "tsmpcctl-1"));  // a broadcast
  EXPECT_FALSE(w.ho->retired());
  w.ho->request(request("r2", msg::AdminKind::ADMIN_RETIRE, "tsmpcctl-1", 0, 0, 2, "oa2-primary"));
  EXPECT_TRUE(w.ho->retired());
  EXPECT_EQ(w.ho->retire_at(), 2u);
  EXPECT_TRUE(w.batch({2})) << "a retired worker takes no more states and wakes the control thread";
  EXPECT_EQ(w.answered, (std::vector<uint32_t>{0, 1}));
}

TEST(Handover, ThePlantsStopEndsTheWorker) {
  Worker w("oa2-primary");
  msg::RunEvent e;
  e.kind(msg::RunEventKind::EVENT_STOP);
  e.source("recorder");
  w.ho->event(e);
  EXPECT_FALSE(w.ho->finished());
  e.source("plant");
  w.ho->event(e);
  EXPECT_TRUE(w.ho->finished());
  EXPECT_FALSE(w.ho->retired());
}
