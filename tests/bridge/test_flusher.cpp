// The bridge's send batching (view::Flusher) against a fake server: one flush per period however
// many samples were published, and a client's send queue bounded, the rest retried.
#include <gtest/gtest.h>

#include "fake_outlet.hpp"
#include "view/flusher.hpp"

namespace tsmpc::view {
namespace {

using namespace std::chrono_literals;

// One channel, client 1 subscribed to it; each sample's frame is 13 header bytes + 7.
struct BridgeFlusher : ::testing::Test {
  Hub hub{{{1, "tsmpc/plant_state", "tsmpc::msg::PlantState", "module tsmpc {};"}}, 64};
  test::FakeOutlet out;
  static constexpr size_t kFrame = kMessageDataHeader + 7;
  void SetUp() override {
    hub.open(1);
    ASSERT_TRUE(hub.handle_text(1, R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1}]})").empty());
  }
  void publish(int n) {
    for (int i = 0; i < n; ++i)
      hub.publish({1, 0, static_cast<uint64_t>(i + 1), std::make_shared<const std::vector<uint8_t>>(7, uint8_t(i))});
  }
};

TEST_F(BridgeFlusher, SamplesPublishedBeforeTheFlushGoOutInOneFlushPerPeriod) {
  Flusher f(hub, out, 20ms, 1 << 20);
  publish(3);
  f.notify();
  f.notify();
  f.notify();
  ASSERT_EQ(out.posted.size(), 1u) << "one flush scheduled for the three";
  out.run_posted();
  ASSERT_EQ(out.timers.size(), 1u);
  EXPECT_EQ(out.timers[0].delay, 20ms);
  EXPECT_TRUE(out.frames[1].empty()) << "nothing sent before the period";
  out.run_timers();
  EXPECT_EQ(out.frames[1].size(), 3u);
  EXPECT_EQ(hub.queued(1), 0u);
  EXPECT_TRUE(out.timers.empty()) << "nothing left: no retry";
  publish(1);
  f.notify();
  EXPECT_EQ(out.posted.size(), 1u) << "after a flush, the next sample schedules the next one";
}

TEST_F(BridgeFlusher, ZeroPeriodFlushesOnTheServersNextTurn) {
  Flusher f(hub, out, 0ms, 1 << 20);
  publish(2);
  f.notify();
  ASSERT_EQ(out.posted.size(), 1u);
  out.run_posted();
  EXPECT_EQ(out.frames[1].size(), 2u);
  EXPECT_TRUE(out.timers.empty());
}

TEST_F(BridgeFlusher, FullSendQueueHoldsTheRestInTheClientsQueueAndRetriesOnce) {
  Flusher f(hub, out, 0ms, 2 * kFrame);  // two frames fill it
  publish(5);
  f.flush();
  EXPECT_EQ(out.frames[1].size(), 2u);
  EXPECT_EQ(hub.queued(1), 3u);
  ASSERT_EQ(out.timers.size(), 1u);
  EXPECT_EQ(out.timers[0].delay, Flusher::kRetry);
  f.flush();  // the queue still full: nothing sent, and no second retry while one is armed
  EXPECT_EQ(out.frames[1].size(), 2u);
  EXPECT_EQ(out.timers.size(), 1u);
  out.queue_bytes[1] = 0;  // the socket took them
  out.run_timers();
  EXPECT_EQ(out.frames[1].size(), 4u);
  ASSERT_EQ(out.timers.size(), 1u) << "one left: retried again";
  out.queue_bytes[1] = 0;
  out.run_timers();
  EXPECT_EQ(out.frames[1].size(), 5u);
  EXPECT_EQ(hub.queued(1), 0u);
  EXPECT_TRUE(out.timers.empty());
  // The frames left in the order the samples were published.
  for (size_t i = 0; i < out.frames[1].size(); ++i) EXPECT_EQ(out.frames[1][i].back(), uint8_t(i));
}

}  // namespace
}  // namespace tsmpc::view
