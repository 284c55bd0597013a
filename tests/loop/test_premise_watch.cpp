// The estimator's premise-bounds events (loop::PremiseWatch): on the transitions only.
#include <gtest/gtest.h>

#include "fakes.hpp"
#include "loop/premise_watch.hpp"

namespace tsmpc::loop {
namespace {

using test::RecordingReporter;

control::PremiseVec z(double z1, double z2) { return Eigen::Vector2d(z1, z2); }

TEST(PremiseWatch, EventsOnTheTransitionsOnly) {
  RecordingReporter rep;
  PremiseWatch w;
  w.observe(0, false, z(0.1, 0.2), rep);
  w.observe(1, true, z(2.5, 0.2), rep);
  w.observe(2, true, z(2.6, 0.2), rep);
  w.observe(3, true, z(2.7, 0.2), rep);
  EXPECT_EQ(w.outside_since(), 1u);
  w.observe(4, false, z(0.3, 0.2), rep);
  w.observe(5, false, z(0.3, 0.2), rep);
  EXPECT_FALSE(w.outside_since());
  ASSERT_EQ(rep.events.size(), 2u);
  EXPECT_EQ(rep.count(msg::RunEventKind::EVENT_OUTSIDE_REGION), 2);
  EXPECT_EQ(rep.events[0].step(), 1u);
  EXPECT_EQ(rep.events[0].text(), "premises left their bounds (clamped from here): theta = [2.500000, 0.200000]");
  EXPECT_EQ(rep.events[1].step(), 4u);
  EXPECT_EQ(rep.events[1].text(), "premises back within their bounds after 3 steps outside (from step 1)");
}

TEST(PremiseWatch, InsideFromTheStartReportsNothing) {
  RecordingReporter rep;
  PremiseWatch w;
  for (uint32_t k = 0; k < 5; ++k) w.observe(k, false, z(0.0, 0.0), rep);
  EXPECT_TRUE(rep.events.empty());
  EXPECT_FALSE(w.outside_since());
}

}  // namespace
}  // namespace tsmpc::loop
