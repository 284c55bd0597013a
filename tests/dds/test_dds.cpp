// Unit tests of the DDS layer: QoS consistency, validation, RAII entities on a private domain.
#include <gtest/gtest.h>

#include <cmath>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/validate.hpp>

namespace tdds = tsmpc::dds;
namespace fdds = eprosima::fastdds::dds;
using namespace std::chrono_literals;

TEST(Qos, LocalControlIsExclusiveWithManualLivelinessOfAFewPeriods) {
  auto q = tdds::qos::local_control_writer(tdds::Mode::realtime, 10ms, 42);
  EXPECT_EQ(q.ownership().kind, fdds::EXCLUSIVE_OWNERSHIP_QOS);
  EXPECT_EQ(q.ownership_strength().value, 42u);
  EXPECT_EQ(q.liveliness().kind, fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS);
  // Lease 1.5 periods, so a standby owns the region within 3 periods of the owner's death; the
  // deadline equals the lease (a 1-period deadline let Fast DDS 2.9 hand a live owner's region
  // to the standby whenever one write was a little late).
  EXPECT_EQ(q.liveliness().lease_duration, tdds::qos::to_duration(15ms));
  EXPECT_EQ(q.deadline().period, tdds::qos::to_duration(15ms));
}

TEST(Qos, LockstepLoopTopicsAreReliableKeepAllVolatile) {
  auto w = tdds::qos::plant_state_writer(tdds::Mode::lockstep, {});
  EXPECT_EQ(w.reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(w.history().kind, fdds::KEEP_ALL_HISTORY_QOS);
  EXPECT_EQ(w.durability().kind, fdds::VOLATILE_DURABILITY_QOS);
  // The participant lease is not the failure detector: long in lockstep (an expiry loses VOLATILE
  // samples and stalls the run), 2 s in realtime, and always far above the local-control
  // liveliness lease that hands a region to its standby.
  EXPECT_EQ(tdds::qos::participant_lease(tdds::Mode::lockstep), 10000ms);
  EXPECT_EQ(tdds::qos::participant_lease(tdds::Mode::realtime), 2000ms);
  EXPECT_LT(tdds::qos::local_control_lease(tdds::Mode::realtime, 10ms) * 10,
            tdds::qos::participant_lease(tdds::Mode::realtime));
  tdds::qos::ParticipantTiming t{tdds::qos::participant_lease(tdds::Mode::lockstep), 2000ms};
  auto p = tdds::qos::participant("x", t);
  EXPECT_EQ(p.wire_protocol().builtin.discovery_config.leaseDuration, tdds::qos::to_duration(10000ms));
  EXPECT_EQ(p.wire_protocol().builtin.discovery_config.leaseDuration_announcementperiod,
            tdds::qos::to_duration(2000ms));
}

TEST(Validate, RefusesNonFiniteAndOutOfRangeRegion) {
  tsmpc::msg::PlantState s;
  EXPECT_FALSE(tdds::invalid(s));
  s.x()[3] = NAN;
  EXPECT_TRUE(tdds::invalid(s));
  tsmpc::msg::LocalControl l;
  l.region(0);
  EXPECT_TRUE(tdds::invalid(l));
  l.region(4);
  EXPECT_FALSE(tdds::invalid(l));
  l.du()[0] = INFINITY;
  EXPECT_TRUE(tdds::invalid(l));
  EXPECT_FALSE(tdds::check_step(3, 3));
  EXPECT_TRUE(tdds::check_step(4, 3));
}

TEST(Entities, EveryTopicQosCreatesEndpointsAndASampleRoundTrips) {
  auto part = tdds::Participant::create(231, "test-dds");
  for (auto mode : {tdds::Mode::lockstep, tdds::Mode::realtime}) {
    tdds::Writer<tsmpc::msg::LocalControl> w(part, tdds::qos::local_control_writer(mode, 10ms, 1));
    tdds::Reader<tsmpc::msg::LocalControl> r(part, tdds::qos::local_control_reader(mode, 10ms));
    tdds::Reader<tsmpc::msg::LocalControl> rr(part, tdds::qos::recorder_reader(tdds::qos::local_control_reader(mode, 10ms)));
    tdds::Writer<tsmpc::msg::PlantState> sw(part, tdds::qos::plant_state_writer(mode, 10ms));
    tdds::Reader<tsmpc::msg::PlantState> sr(part, tdds::qos::plant_state_reader(mode, 10ms));
    tdds::Writer<tsmpc::msg::Membership> mw(part, tdds::qos::membership_writer(mode, 10ms));
    tdds::Writer<tsmpc::msg::Command> cw(part, tdds::qos::command_writer(mode, 10ms));
    tdds::Reader<tsmpc::msg::Command> cr(part, tdds::qos::command_reader(mode, 10ms));
    tdds::Waiter ws;
    ws.attach(r.condition());
    tsmpc::msg::LocalControl l;
    l.region(2);
    l.step(7);
    // Wait (event-based) for the local match, then for the sample.
    {
      tdds::Waiter mw_wait;
      mw_wait.attach(w.condition(fdds::StatusMask::publication_matched()));
      while (w.matched() < 2) ASSERT_FALSE(mw_wait.wait(5s).empty());
    }
    ASSERT_TRUE(w.write(l));
    tsmpc::msg::LocalControl got;
    bool ok = false;
    for (int i = 0; i < 10 && !ok; ++i) {
      ok = r.take(got);
      if (!ok) ws.wait(1s);
    }
    ASSERT_TRUE(ok);
    EXPECT_EQ(got.step(), 7u);
    EXPECT_EQ(got.region(), 2);
  }
  tdds::Writer<tsmpc::msg::ControllerConfig> ccw(part, tdds::qos::controller_config_writer());
  tdds::Reader<tsmpc::msg::ControllerConfig> ccr(part, tdds::qos::controller_config_reader());
  tdds::Writer<tsmpc::msg::RunEvent> ew(part, tdds::qos::run_event_writer());
  tdds::Reader<tsmpc::msg::RunEvent> er(part, tdds::qos::recorder_reader(tdds::qos::run_event_reader()));
  tdds::Writer<tsmpc::msg::RunInfo> iw(part, tdds::qos::run_info_writer());
  tdds::Reader<tsmpc::msg::RunInfo> ir(part, tdds::qos::run_info_reader());
}
