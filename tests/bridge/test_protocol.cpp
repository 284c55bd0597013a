// The bridge's protocol and client sessions in-process (common/view): frames byte by byte against
// the spec's layout, the client messages' errors, the bounded queue's drop-oldest accounting.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "view/protocol.hpp"
#include "view/session.hpp"

namespace view = tsmpc::view;
using nlohmann::json;

namespace {

std::vector<view::Channel> two_channels() {
  return {{1, "tsmpc/plant_state", "tsmpc::msg::PlantState", "module tsmpc {};"},
          {2, "tsmpc/command", "tsmpc::msg::Command", "module tsmpc {};"}};
}

view::Sample sample(uint32_t channel, uint64_t t, std::vector<uint8_t> bytes, uint32_t instance = 0) {
  return {channel, instance, t, std::make_shared<const std::vector<uint8_t>>(std::move(bytes))};
}

std::string message_of(const std::string& status) { return json::parse(status).at("message").get<std::string>(); }

}  // namespace

TEST(BridgeProtocol, MessageDataFrameIsLittleEndianOpcodeSubscriptionTimePayload) {
  std::vector<uint8_t> out;
  const uint8_t payload[] = {0x00, 0x01, 0x00, 0x00, 0xAB};
  view::message_data_frame(0x01020304u, 0x1122334455667788ull, payload, sizeof payload, out);
  const std::vector<uint8_t> expected = {0x01, 0x04, 0x03, 0x02, 0x01, 0x88, 0x77, 0x66, 0x55,
                                         0x44, 0x33, 0x22, 0x11, 0x00, 0x01, 0x00, 0x00, 0xAB};
  EXPECT_EQ(out, expected);
}

TEST(BridgeProtocol, SubprotocolIsEitherFoxgloveName) {
  EXPECT_EQ(view::choose_subprotocol({"foxglove.websocket.v1"}), "foxglove.websocket.v1");
  EXPECT_EQ(view::choose_subprotocol({"x", "foxglove.sdk.v1"}), "foxglove.sdk.v1");
  EXPECT_FALSE(view::choose_subprotocol({}));
  EXPECT_FALSE(view::choose_subprotocol({"foxglove.websocket.v2"}));
}

TEST(BridgeProtocol, AdvertiseAndServerInfoCarryTheSpecFields) {
  const json a = json::parse(view::advertise_json(two_channels()));
  EXPECT_EQ(a["op"], "advertise");
  ASSERT_EQ(a["channels"].size(), 2u);
  EXPECT_EQ(a["channels"][1]["id"], 2);
  EXPECT_EQ(a["channels"][1]["topic"], "tsmpc/command");
  EXPECT_EQ(a["channels"][1]["encoding"], "cdr");
  EXPECT_EQ(a["channels"][1]["schemaEncoding"], "omgidl");
  EXPECT_EQ(a["channels"][1]["schemaName"], "tsmpc::msg::Command");
  const json s = json::parse(view::server_info_json("b", "7", {{"run_id", "r1"}}));
  EXPECT_EQ(s["op"], "serverInfo");
  EXPECT_EQ(s["metadata"]["run_id"], "r1");
  EXPECT_TRUE(s["capabilities"].is_array());
  const json st = json::parse(view::status_json(view::StatusLevel::error, "m"));
  EXPECT_EQ(st["level"], 2);
}

TEST(BridgeProtocol, BadClientMessagesAreNamedErrors) {
  view::Session s(two_channels(), 4);
  const auto one = [&](const std::string& text) {
    const auto r = s.handle_text(text);
    EXPECT_EQ(r.size(), 1u) << text;
    return r.empty() ? std::string() : message_of(r[0]);
  };
  EXPECT_EQ(one("{not json"), "bad message: not JSON");
  EXPECT_EQ(one("42"), "bad message: not a JSON object");
  EXPECT_EQ(one(R"({"subscriptions": []})"), "bad message: no \"op\" string");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":{}})"), "bad message: subscribe: \"subscriptions\" is not an array");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":1}]})"),
            "bad message: subscribe: subscriptions[0].channelId is missing");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":-1,"channelId":1}]})"),
            "bad message: subscribe: subscriptions[0].id is not an unsigned 32-bit integer");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":1}]})"),
            "bad message: subscribe: subscriptions[0].id is not an unsigned 32-bit integer");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":3}]})"), "subscribe: unknown channel 3");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":0}]})"), "subscribe: unknown channel 0");
  EXPECT_EQ(one(R"({"op":"unsubscribe","subscriptionIds":[9]})"), "unsubscribe: unknown subscription 9");
  EXPECT_EQ(one(R"({"op":"unsubscribe","subscriptionIds":["a"]})"),
            "bad message: unsubscribe: subscriptionIds[0] is not an unsigned 32-bit integer");
  EXPECT_EQ(one(R"({"op":"getParameters","parameterNames":[]})"),
            "op \"getParameters\" is not supported by this server (read-only: subscribe and unsubscribe)");
  EXPECT_TRUE(s.handle_text(R"({"op":"subscribe","subscriptions":[{"id":5,"channelId":1}]})").empty());
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":5,"channelId":2}]})"),
            "subscribe: subscription id 5 is already in use");
  EXPECT_EQ(one(R"({"op":"subscribe","subscriptions":[{"id":6,"channelId":1}]})"),
            "subscribe: channel 1 is already subscribed (subscription 5)");
  EXPECT_EQ(message_of(s.handle_binary(3)), "binary message of 3 bytes refused: this server is read-only (no clientPublish)");
  EXPECT_EQ(s.subscription_of(1), 5u);
  EXPECT_FALSE(s.subscription_of(2));
}

TEST(BridgeProtocol, FullQueueDropsItsTopicsOldestAndCountsIt) {
  view::Session s(two_channels(), 2);
  ASSERT_TRUE(s.handle_text(R"({"op":"subscribe","subscriptions":[{"id":10,"channelId":1},{"id":20,"channelId":2}]})").empty());
  // 1..5 alternate between the channels: channel 1 gets 1, 3, 5 and keeps 3, 5 (2 a topic);
  // channel 2 keeps 2, 4; they leave in the order offered.
  for (uint8_t i = 1; i <= 5; ++i) s.offer(sample(i % 2 ? 1 : 2, i, {i}));
  EXPECT_EQ(s.queued(), 4u);
  EXPECT_EQ(s.dropped(), 1u);
  const auto report = s.drop_report();
  ASSERT_TRUE(report);
  EXPECT_EQ(json::parse(*report)["level"], 1);
  EXPECT_EQ(message_of(*report),
            "client too slow: dropped the oldest of its queues (2 samples a topic and instance): 1 of tsmpc/plant_state (1 in all)");
  EXPECT_FALSE(s.drop_report()) << "reported once";
  std::vector<uint8_t> f;
  const std::vector<std::pair<uint32_t, uint8_t>> expected = {{20, 2}, {10, 3}, {20, 4}, {10, 5}};
  for (const auto& [sub, value] : expected) {
    ASSERT_TRUE(s.next_frame(f));
    ASSERT_EQ(f.size(), view::kMessageDataHeader + 1);
    EXPECT_EQ(f[1], sub);
    EXPECT_EQ(f[5], value) << "receive time";
    EXPECT_EQ(f[13], value) << "payload";
  }
  EXPECT_FALSE(s.next_frame(f));
  EXPECT_EQ(s.queued(), 0u);
}

// The end of a run as the recorder's last batches bring it: the last state, then a burst of
// another topic. The burst drops only its own oldest; the last state is still sent, first.
TEST(BridgeProtocol, BurstOfOneTopicKeepsAnothersNewest) {
  view::Session s(two_channels(), 3);
  ASSERT_TRUE(s.handle_text(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1},{"id":2,"channelId":2}]})").empty());
  s.offer(sample(1, 100, {100}));
  for (uint8_t i = 1; i <= 10; ++i) s.offer(sample(2, i, {i}));
  EXPECT_EQ(s.queued(), 4u);
  EXPECT_EQ(s.dropped(), 7u);
  std::vector<uint8_t> f;
  const std::vector<std::pair<uint32_t, uint8_t>> expected = {{1, 100}, {2, 8}, {2, 9}, {2, 10}};
  for (const auto& [sub, value] : expected) {
    ASSERT_TRUE(s.next_frame(f));
    EXPECT_EQ(f[1], sub);
    EXPECT_EQ(f[13], value) << "payload";
  }
  EXPECT_FALSE(s.next_frame(f));
  EXPECT_EQ(message_of(*s.drop_report()),
            "client too slow: dropped the oldest of its queues (3 samples a topic and instance): 7 of tsmpc/command (7 in all)");
}

// One topic of several instances (the regions' local controls): a burst of one region (its
// samples reached the recorder late) drops only that region's oldest; another's newest stays.
TEST(BridgeProtocol, BurstOfOneInstanceKeepsAnothersNewest) {
  view::Session s(two_channels(), 2);
  ASSERT_TRUE(s.handle_text(R"({"op":"subscribe","subscriptions":[{"id":7,"channelId":2}]})").empty());
  s.offer(sample(2, 50, {50}, 1));
  for (uint8_t i = 1; i <= 6; ++i) s.offer(sample(2, i, {i}, 2));
  EXPECT_EQ(s.queued(), 3u);
  EXPECT_EQ(s.dropped(), 4u);
  std::vector<uint8_t> f;
  for (const uint8_t value : {50, 5, 6}) {
    ASSERT_TRUE(s.next_frame(f));
    EXPECT_EQ(f[1], 7);
    EXPECT_EQ(f[13], value) << "payload";
  }
  EXPECT_FALSE(s.next_frame(f));
  // Unsubscribing forgets every instance's queue of the channel.
  s.offer(sample(2, 60, {60}, 1));
  s.offer(sample(2, 61, {61}, 3));
  ASSERT_TRUE(s.handle_text(R"({"op":"unsubscribe","subscriptionIds":[7]})").empty());
  EXPECT_EQ(s.queued(), 0u);
  EXPECT_FALSE(s.next_frame(f));
}

TEST(BridgeProtocol, UnsubscribeForgetsWhatWasQueuedWithoutCountingADrop) {
  view::Session s(two_channels(), 8);
  ASSERT_TRUE(s.handle_text(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1},{"id":2,"channelId":2}]})").empty());
  s.offer(sample(1, 1, {1}));
  s.offer(sample(2, 2, {2}));
  ASSERT_TRUE(s.handle_text(R"({"op":"unsubscribe","subscriptionIds":[1]})").empty());
  EXPECT_EQ(s.queued(), 1u);
  EXPECT_EQ(s.dropped(), 0u);
  s.offer(sample(1, 3, {3}));  // no longer subscribed
  EXPECT_EQ(s.queued(), 1u);
}

TEST(BridgeProtocol, HubQueuesOnlyForSubscribersAndSaysWhoWantsAChannel) {
  view::Hub hub(two_channels(), 2);
  hub.open(1);
  hub.open(2);
  EXPECT_FALSE(hub.wanted(1));
  EXPECT_TRUE(hub.handle_text(1, R"({"op":"subscribe","subscriptions":[{"id":0,"channelId":1}]})").empty());
  EXPECT_TRUE(hub.wanted(1));
  EXPECT_FALSE(hub.wanted(2));
  EXPECT_FALSE(hub.wanted(3));
  EXPECT_TRUE(hub.publish(sample(1, 1, {1})));
  EXPECT_FALSE(hub.publish(sample(2, 1, {1})));
  EXPECT_EQ(hub.queued(1), 1u);
  EXPECT_EQ(hub.queued(2), 0u);
  for (int i = 0; i < 3; ++i) hub.publish(sample(1, 1, {1}));
  EXPECT_EQ(hub.dropped(1), 2u) << "2 a topic";
  hub.close(1);
  EXPECT_FALSE(hub.wanted(1)) << "the subscriber left";
  EXPECT_EQ(hub.channel_of("tsmpc/command"), 2u);
  EXPECT_FALSE(hub.channel_of("tsmpc/nothing"));
}

// A durable channel (RunInfo): the hub keeps its newest sample per instance, wanted or not, and
// a client subscribing later gets those first, as a TRANSIENT_LOCAL reader joining late; a
// client already subscribed gets each once, and a volatile channel keeps nothing.
TEST(BridgeProtocol, DurableChannelGivesALateSubscriberItsNewestPerInstance) {
  std::vector<view::Channel> channels = two_channels();
  channels[1].durable = true;  // channel 2
  view::Hub hub(channels, 8);
  EXPECT_TRUE(hub.wanted(2)) << "durable: kept even with no subscriber";
  EXPECT_FALSE(hub.wanted(1));
  hub.publish(sample(2, 1, {1}, 1));
  hub.publish(sample(2, 2, {2}, 2));
  hub.publish(sample(2, 3, {3}, 1));  // replaces instance 1's
  hub.publish(sample(1, 4, {4}));     // volatile: nobody subscribed, nothing kept
  hub.open(7);
  ASSERT_TRUE(hub.handle_text(7, R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1},{"id":2,"channelId":2}]})").empty());
  EXPECT_EQ(hub.queued(7), 2u);
  std::vector<uint8_t> f;
  std::vector<uint8_t> got;
  while (hub.next_frame(7, f)) got.push_back(f[13]);
  EXPECT_EQ(got, (std::vector<uint8_t>{3, 2})) << "instance 1's newest, then instance 2's";
  // Subscribing again to another channel does not repeat them.
  ASSERT_TRUE(hub.handle_text(7, R"({"op":"unsubscribe","subscriptionIds":[1]})").empty());
  ASSERT_TRUE(hub.handle_text(7, R"({"op":"subscribe","subscriptions":[{"id":3,"channelId":1}]})").empty());
  EXPECT_EQ(hub.queued(7), 0u);
  hub.publish(sample(2, 5, {5}, 2));
  EXPECT_EQ(hub.queued(7), 1u) << "a subscriber gets each new durable sample once";
}

// The run so far, for a client that subscribes late: the hub's history (every sample of the
// channels that are not durable, in the order published) is replayed to it after the durable
// samples and before anything published after its subscription, whatever its queue's capacity:
// a replayed sample is read from the history as the socket takes it, never dropped for a slow
// client.
TEST(BridgeProtocol, LateSubscriberGetsTheRunSoFarThenWhatFollows) {
  std::vector<view::Channel> channels = two_channels();
  channels.push_back({3, "tsmpc/run_info", "tsmpc::msg::RunInfo", "module tsmpc {};", true});
  view::Hub hub(channels, 2, 100);
  EXPECT_TRUE(hub.wanted(1)) << "a history is held: every channel is serialised";
  hub.publish(sample(3, 0, {100}));  // RunInfo
  for (uint8_t i = 1; i <= 5; ++i) {
    hub.publish(sample(1, i, {i}));
    hub.publish(sample(2, i, {static_cast<uint8_t>(10 + i)}, i % 2));
  }
  hub.open(1);
  ASSERT_TRUE(hub.handle_text(1, R"({"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":8,"channelId":3}]})").empty());
  EXPECT_EQ(hub.queued(1), 1u + 10u) << "RunInfo queued, and the 10 held samples (of every channel) to read";
  hub.publish(sample(1, 6, {6}));
  hub.publish(sample(2, 6, {16}));  // not subscribed
  std::vector<uint8_t> f, got;
  std::vector<uint32_t> subs;
  while (hub.next_frame(1, f)) {
    got.push_back(f[13]);
    subs.push_back(f[1] | f[2] << 8 | f[3] << 16 | uint32_t{f[4]} << 24);
  }
  EXPECT_EQ(got, (std::vector<uint8_t>{100, 1, 2, 3, 4, 5, 6})) << "RunInfo, the run so far of channel 1, then the new";
  EXPECT_EQ(subs, (std::vector<uint32_t>{8, 7, 7, 7, 7, 7, 7}));
  EXPECT_EQ(hub.dropped(1), 0u) << "a replay is not limited by the queue's capacity of 2";
  EXPECT_EQ(hub.queued(1), 0u);

  // Subscribing to channel 2 later replays its history (not channel 1's again).
  ASSERT_TRUE(hub.handle_text(1, R"({"op":"subscribe","subscriptions":[{"id":9,"channelId":2}]})").empty());
  got.clear();
  while (hub.next_frame(1, f)) got.push_back(f[13]);
  EXPECT_EQ(got, (std::vector<uint8_t>{11, 12, 13, 14, 15, 16}));
}

// A bounded history lets the oldest go: a late subscriber is told what it does not get, and what
// the history lets go of while a replay has not yet read it is counted as dropped for that client.
TEST(BridgeProtocol, BoundedHistoryTellsWhatALateSubscriberMisses) {
  view::Hub hub(two_channels(), 8, 4);
  for (uint8_t i = 1; i <= 6; ++i) hub.publish(sample(1, i, {i}));
  hub.open(1);
  const auto replies = hub.handle_text(1, R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1}]})");
  ASSERT_EQ(replies.size(), 1u);
  EXPECT_EQ(message_of(replies[0]),
            "the bridge holds the run's newest 4 samples (--history): the 2 before them are not replayed");
  std::vector<uint8_t> f;
  ASSERT_TRUE(hub.next_frame(1, f));
  EXPECT_EQ(f[13], 3);
  for (uint8_t i = 7; i <= 9; ++i) hub.publish(sample(1, i, {i}));  // lets 3, 4 and 5 go
  std::vector<uint8_t> got;
  while (hub.next_frame(1, f)) got.push_back(f[13]);
  EXPECT_EQ(got, (std::vector<uint8_t>{6, 7, 8, 9})) << "4 and 5 were let go before the client took them";
  EXPECT_EQ(hub.dropped(1), 2u);
  const auto report = hub.drop_report(1);
  ASSERT_TRUE(report);
  EXPECT_NE(message_of(*report).find("2 of the run's replay"), std::string::npos) << *report;
}
