// The bridge's client side with a fake clock and a fake server: the end of the view of a run
// (view::RunEnd, and view::Front doing what it says: the wait for the recorder's last batch, a
// client with data waits, an empty one is closed behind its statuses, the deadline cuts and names
// what was held, no client left stops the server), what a client gets when it connects, the log
// of its leaving, and the reports once a second.
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

#include <nlohmann/json.hpp>
#include <spdlog/sinks/ostream_sink.h>

#include "fake_outlet.hpp"
#include "view/closing.hpp"
#include "view/front.hpp"

namespace tsmpc::view {
namespace {

using namespace std::chrono_literals;
const Clock::time_point t0 = Clock::time_point() + 1h;

TEST(BridgeRunEnd, AwaitsTheLastBatchWhileTheRecorderIsMatchedWithinItsBound) {
  const RunEnd end(t0, 10s);
  EXPECT_TRUE(end.awaiting_last(t0, /*last_seen=*/false, /*recorder_matched=*/true));
  EXPECT_TRUE(end.awaiting_last(t0 + RunEnd::kLastBatchWait - 1ms, false, true));
  EXPECT_FALSE(end.awaiting_last(t0 + RunEnd::kLastBatchWait, false, true)) << "the bound";
  EXPECT_FALSE(end.awaiting_last(t0, true, true)) << "it came";
  EXPECT_FALSE(end.awaiting_last(t0, false, false)) << "the recorder is gone: none to wait for";
}

TEST(BridgeRunEnd, ClientWithDataWaitsAnEmptyOneIsClosedOnce) {
  RunEnd end(t0, 10s);
  end.begin_closing(t0);
  auto s = end.step(t0 + 10ms, {{1, /*queued=*/3, 0, 0}, {2, 0, 0, /*dropped=*/5}});
  ASSERT_EQ(s.close.size(), 1u);
  EXPECT_EQ(s.close[0].client, 2u);
  EXPECT_EQ(s.close[0].handshake, 10990ms) << "what is left of the close timeout, and a second: ours cuts first";
  EXPECT_EQ(s.close[0].line(), "client 2: its queues are sent (5 samples dropped for it): closing behind them");
  EXPECT_TRUE(s.cut.empty());
  EXPECT_FALSE(s.stop) << "a close frame sent does not remove its client";
  s = end.step(t0 + 20ms, {{1, 0, /*buffered=*/100, 0}, {2, 0, 0, 5}});
  EXPECT_TRUE(s.close.empty()) << "client 1's bytes still wait in the server's send queue; client 2 is closed already";
  s = end.step(t0 + 30ms, {{1, 0, 0, 0}, {2, 0, 0, 5}});
  ASSERT_EQ(s.close.size(), 1u);
  EXPECT_EQ(s.close[0].client, 1u);
  EXPECT_FALSE(s.stop);
  s = end.step(t0 + 40ms, {});
  EXPECT_TRUE(s.stop) << "every client answered its close";
  EXPECT_TRUE(s.close.empty());
}

TEST(BridgeRunEnd, DeadlineCutsEveryClientLeftAndNamesWhatWasHeld) {
  RunEnd end(t0, 1500ms);
  end.begin_closing(t0);
  ASSERT_EQ(end.step(t0, {{2, 0, 0, 0}}).close.size(), 1u);  // closed, never answers
  const auto s = end.step(t0 + 1500ms, {{1, 4, 512, 7}, {2, 0, 0, 0}});
  EXPECT_TRUE(s.stop);
  EXPECT_TRUE(s.close.empty());
  ASSERT_EQ(s.cut.size(), 2u);
  EXPECT_FALSE(s.cut[0].close_sent);
  EXPECT_EQ(s.cut[0].line(1.5),
            "client 1: not done within --close-timeout 1.5 s: cut, never closed; 4 samples still queued and 512 bytes "
            "in the server's send queue dropped, beside the 7 dropped while it was too slow");
  EXPECT_TRUE(s.cut[1].close_sent);
  EXPECT_EQ(s.cut[1].line(10),
            "client 2: not done within --close-timeout 10 s: cut, its close unanswered (not all read); 0 samples still "
            "queued and 0 bytes in the server's send queue dropped, beside the 0 dropped while it was too slow");
}

TEST(BridgeRunEnd, NoClientStopsAtOnce) {
  RunEnd end(t0, 10s);
  end.begin_closing(t0);
  const auto s = end.step(t0, {});
  EXPECT_TRUE(s.stop);
  EXPECT_TRUE(s.close.empty());
  EXPECT_TRUE(s.cut.empty());
}

// The client side: a hub of one channel, a fake server, a fake clock, the log kept as "level text".
struct BridgeFront : ::testing::Test {
  Hub hub{{{1, "tsmpc/plant_state", "tsmpc::msg::PlantState", "module tsmpc {};"}}, 64};
  test::FakeOutlet out;
  std::ostringstream log_text;
  spdlog::logger log{"test", std::make_shared<spdlog::sinks::ostream_sink_st>(log_text)};
  Clock::time_point now = t0;
  std::vector<Asset> assets;
  Front front{hub, log, {"tsmpc-bridge", "42", 2.0}, assets, [this] { return now; }};
  WsHandlers h = front.handlers([] { return Metadata{{"run_id", "r1"}}; });
  void SetUp() override {
    log.set_pattern("%l %v");
    front.attach(out);
  }
  void connect(uint64_t c) {
    out.connected.insert(c);
    h.open(c);
  }
  std::vector<std::string> logs() const {
    std::vector<std::string> lines;
    std::istringstream in(log_text.str());
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    return lines;
  }
  bool logged(const std::string& line) const {
    const auto l = logs();
    return std::find(l.begin(), l.end(), line) != l.end();
  }
};

TEST_F(BridgeFront, ConnectingClientGetsServerInfoAndTheChannelsAndLeavingIsLogged) {
  connect(1);
  ASSERT_EQ(out.texts[1].size(), 2u);
  const auto info = nlohmann::json::parse(out.texts[1][0]);
  EXPECT_EQ(info["op"], "serverInfo");
  EXPECT_EQ(info["name"], "tsmpc-bridge");
  EXPECT_EQ(info["sessionId"], "42");
  EXPECT_EQ(info["metadata"]["run_id"], "r1");
  EXPECT_EQ(nlohmann::json::parse(out.texts[1][1])["channels"][0]["topic"], "tsmpc/plant_state");
  h.text(1, "not json");
  ASSERT_EQ(out.texts[1].size(), 3u);
  EXPECT_EQ(nlohmann::json::parse(out.texts[1][2])["op"], "status");
  h.close(1, /*answered=*/true);
  connect(2);
  h.close(2, false);
  EXPECT_EQ(logs(), (std::vector<std::string>{"info client 1 connected", "info client 1 gone (0 samples dropped for it)",
                                              "info client 2 connected",
                                              "warning client 2 gone without a close: what it had not read is lost "
                                              "(0 samples dropped for it before)"}));
  EXPECT_TRUE(hub.clients().empty());
}

TEST_F(BridgeFront, RunEndClosesEachClientBehindWhatWasHeldForItThenStops) {
  connect(1);
  connect(2);
  ASSERT_TRUE(hub.handle_text(1, R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1}]})").empty());
  hub.publish({1, 0, 1, std::make_shared<const std::vector<uint8_t>>(3, uint8_t(0))});  // held for client 1
  bool last = false;
  int final_taken = 0;
  front.end_run({[&] { return last; }, [] { return true; },
                 [&] {
                   ++final_taken;
                   return std::vector<std::string>{"tsmpc/run_event: 1 samples of writers not admitted"};
                 }});
  EXPECT_TRUE(out.closes.empty()) << "the recorder's last batch first";
  ASSERT_EQ(out.timers.size(), 1u);
  EXPECT_EQ(out.timers[0].delay, RunEnd::kPoll);
  last = true;
  now += 10ms;
  out.run_timers();
  EXPECT_EQ(final_taken, 1);
  ASSERT_EQ(out.closes.size(), 1u) << "client 2 holds nothing; client 1 a sample";
  EXPECT_EQ(out.closes[0].client, 2u);
  EXPECT_EQ(out.closes[0].code, 1000);
  EXPECT_EQ(out.closes[0].reason, "run ended");
  EXPECT_EQ(out.closes[0].handshake, 3000ms);
  EXPECT_EQ(nlohmann::json::parse(out.texts[2].back())["message"], "tsmpc/run_event: 1 samples of writers not admitted");
  std::vector<uint8_t> frame;
  while (hub.next_frame(1, frame)) out.send_binary(1, frame);  // the flusher's work
  now += 10ms;
  out.run_timers();
  EXPECT_EQ(out.closes.size(), 1u) << "its frame still waits in the server's send queue";
  out.queue_bytes[1] = 0;
  now += 10ms;
  out.run_timers();
  ASSERT_EQ(out.closes.size(), 2u);
  EXPECT_EQ(out.closes[1].client, 1u);
  EXPECT_EQ(final_taken, 1) << "the final lines are taken once";
  EXPECT_FALSE(out.stopped);
  out.connected.clear();  // both answered
  now += 10ms;
  out.run_timers();
  EXPECT_TRUE(out.stopped);
  EXPECT_TRUE(out.timers.empty());
  EXPECT_TRUE(logged("info the plant stopped the run: the recorder's last batch, what is queued, then closing"));
  EXPECT_TRUE(logged("info client 1: its queues are sent (0 samples dropped for it): closing behind them"));
}

TEST_F(BridgeFront, LastBatchThatNeverComesIsSaidAndTheDeadlineCutsAStalledClient) {
  connect(1);
  out.queue_bytes[1] = 4096;  // a client that does not read
  front.end_run({[] { return false; }, [] { return false; }, [] { return std::vector<std::string>{}; }});
  EXPECT_TRUE(logged("warning the recorder's last batch did not come: the view may miss the run's end"))
      << "the recorder is gone: nothing to wait for";
  ASSERT_EQ(out.timers.size(), 1u);
  now += 2s;
  out.run_timers();
  EXPECT_TRUE(out.stopped);
  EXPECT_TRUE(out.closes.empty());
  EXPECT_TRUE(logged("warning client 1: not done within --close-timeout 2 s: cut, never closed; 0 samples still queued "
                     "and 4096 bytes in the server's send queue dropped, beside the 0 dropped while it was too slow"));
}

TEST_F(BridgeFront, ReportsGoToEveryClientOnceASecondWithItsDrops) {
  connect(1);
  connect(2);
  front.report_every_second([] { return std::vector<std::string>{"a line"}; });
  ASSERT_EQ(out.timers.size(), 1u);
  EXPECT_EQ(out.timers[0].delay, 1000ms);
  out.run_timers();
  for (uint64_t c : {1u, 2u}) {
    ASSERT_EQ(out.texts[c].size(), 3u);
    EXPECT_EQ(nlohmann::json::parse(out.texts[c][2])["message"], "a line");
    EXPECT_EQ(nlohmann::json::parse(out.texts[c][2])["level"], 1);
  }
  EXPECT_EQ(out.timers.size(), 1u) << "and again a second later";
}

}  // namespace
}  // namespace tsmpc::view
