// What the bridge serves and how it reports (common/view, no DDS): its channel table with the
// durable ones, the page's files by path, loopback addresses, the "not forwarded" lines and the
// receive order of a loop batch's samples.
#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <vector>

#include "view/receive_order.hpp"
#include "view/site.hpp"
#include "view/unforwarded.hpp"

namespace tsmpc::view {
namespace {

TEST(BridgeSite, ChannelsAreEveryTopicInOrderAndOnlyRunInfoAndConfigsAreDurable) {
  const auto c = bridge_channels("module tsmpc {};");
  const std::vector<std::string> topics = {"tsmpc/plant_state",  "tsmpc/membership",       "tsmpc/local_control",
                                           "tsmpc/command",      "tsmpc/controller_config", "tsmpc/run_info",
                                           "tsmpc/run_event",    "tsmpc/run_diagnostic",    "tsmpc/admin_request",
                                           "tsmpc/admin_reply"};
  ASSERT_EQ(c.size(), topics.size());
  for (size_t i = 0; i < c.size(); ++i) {
    EXPECT_EQ(c[i].id, i + 1);
    EXPECT_EQ(c[i].topic, topics[i]);
    EXPECT_EQ(c[i].schema, "module tsmpc {};");
    EXPECT_EQ(c[i].durable, c[i].topic == "tsmpc/run_info" || c[i].topic == "tsmpc/controller_config") << c[i].topic;
  }
  EXPECT_EQ(c[0].schema_name, "tsmpc::msg::PlantState");
  EXPECT_EQ(c[7].schema_name, "tsmpc::msg::RunEvent") << "diagnostics are run events";
}

TEST(BridgeSite, AssetsAreServedByPathAndAnythingElseIsANamed404) {
  const char page[] = "<html>";
  const std::vector<Asset> assets = {{"/index.html", "text/html; charset=utf-8", page, 6},
                                     {"/view.js", "text/javascript; charset=utf-8", "x", 1}};
  const auto root = serve_asset("/?run=1", assets);
  EXPECT_EQ(root.status, 200);
  EXPECT_EQ(root.content_type, "text/html; charset=utf-8");
  EXPECT_EQ(root.body, "<html>");
  EXPECT_EQ(serve_asset("/view.js", assets).body, "x");
  const auto missing = serve_asset("/nothing.css?x", assets);
  EXPECT_EQ(missing.status, 404);
  EXPECT_EQ(missing.content_type, "text/plain");
  EXPECT_EQ(missing.body, "not found: /nothing.css\n");
}

TEST(BridgeSite, OnlyLoopbackAddressesStayOnTheHost) {
  for (const char* a : {"127.0.0.1", "127.1.2.3", "::1", "localhost"}) EXPECT_TRUE(is_loopback(a)) << a;
  for (const char* a : {"0.0.0.0", "10.0.0.1", "::", "128.0.0.1"}) EXPECT_FALSE(is_loopback(a)) << a;
}

TEST(BridgeSite, UnforwardedLineOnlyWhenACountChanged) {
  Unforwarded u;
  EXPECT_FALSE(u.report("tsmpc/command", 0, 0, 0, "not forwarded")) << "nothing to say";
  EXPECT_EQ(u.report("tsmpc/command", 2, 1, 0, "by the recorder: not recorded, not forwarded"),
            "tsmpc/command: 2 samples of writers not admitted (by the recorder: not recorded, not forwarded), 1 lost "
            "before the bridge (best effort), 0 not serialisable");
  EXPECT_FALSE(u.report("tsmpc/command", 2, 1, 0, "not forwarded")) << "unchanged";
  EXPECT_EQ(u.report("tsmpc/command", 2, 1, 3, "not forwarded"),
            "tsmpc/command: 2 samples of writers not admitted (not forwarded), 1 lost before the bridge (best "
            "effort), 3 not serialisable");
}

TEST(BridgeSite, BatchSamplesGoInReceiveOrderTiesToTheEarlierArray) {
  // states, memberships, local controls, commands of a batch, each in receive order.
  const std::vector<std::vector<int64_t>> t = {{10, 40}, {20, 40}, {21, 22, 23, 24}, {30}};
  const std::vector<ArrayIndex> expected = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {2, 2},
                                            {2, 3}, {3, 0}, {0, 1}, {1, 1}};
  EXPECT_EQ(receive_order(t), expected);
  EXPECT_TRUE(receive_order({{}, {}, {}, {}}).empty());
  EXPECT_EQ(receive_order({{}, {5}, {}, {}}), (std::vector<ArrayIndex>{{1, 0}}));
  // The largest time is a time like any other, not the end of an array.
  const int64_t max = std::numeric_limits<int64_t>::max();
  EXPECT_EQ(receive_order({{max}, {1}}), (std::vector<ArrayIndex>{{1, 0}, {0, 0}}));
}

}  // namespace
}  // namespace tsmpc::view
