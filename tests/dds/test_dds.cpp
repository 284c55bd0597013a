// Unit tests of the DDS layer: QoS consistency, validation, RAII entities on a private domain.
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <mutex>
#include <sstream>
#include <set>
#include <string>
#include <stdexcept>
#include <thread>
#include <vector>

#include <tsmpc/dds/entities.hpp>
#include "proc/process.hpp"
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/shm.hpp>
#include <tsmpc/dds/service.hpp>
#include <tsmpc/dds/signals.hpp>
#include <tsmpc/dds/validate.hpp>

namespace tdds = tsmpc::dds;
namespace fdds = eprosima::fastdds::dds;
using namespace std::chrono_literals;

namespace {
// The fixed domains of these tests (one test each, outside domain_for's 100..230): their Fast DDS
// port files outlive the participants, so each run removes the ones no process holds any more.
class ShmCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    for (int d : {81, 82, 83, 84, 85, 86, 87, 88, 89, 231}) tdds::shm::remove_unheld(tdds::shm::domain_port_files(d));
  }
};
const auto* const kShmCleanup = ::testing::AddGlobalTestEnvironment(new ShmCleanup);
// The realtime loop setting of a program that parses no common options: the options' defaults.
const tdds::qos::RealtimeLoop kLoop{};
}  // namespace

TEST(Qos, LocalControlIsExclusiveWithManualLivelinessOfAFewPeriods) {
  auto q = tdds::qos::local_control_writer(tdds::Mode::realtime, 10ms, kLoop, 42, tdds::qos::Failover::on);
  EXPECT_EQ(q.ownership().kind, fdds::EXCLUSIVE_OWNERSHIP_QOS);
  EXPECT_EQ(q.ownership_strength().value, 42u);
  EXPECT_EQ(q.liveliness().kind, fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS);
  // Lease 1.5 periods, so a standby owns the region within 3 periods of the owner's death; the
  // deadline equals the lease (a 1-period deadline let Fast DDS 2.9 hand a live owner's region
  // to the standby whenever one write was a little late).
  EXPECT_EQ(q.liveliness().lease_duration, tdds::qos::to_duration(15ms));
  EXPECT_EQ(q.deadline().period, tdds::qos::to_duration(15ms));
  const auto r = tdds::qos::local_control_reader(tdds::Mode::realtime, 10ms, kLoop, tdds::qos::Failover::on);
  EXPECT_EQ(r.liveliness().lease_duration, tdds::qos::to_duration(15ms));
  EXPECT_EQ(r.deadline().period, tdds::qos::to_duration(15ms));
}

// Without failover (the default deployment: no standby) ownership is still exclusive (live swap
// by strength) but no timer runs per sample: no liveliness lease, no deadline.
TEST(Qos, LocalControlWithoutFailoverHasNoPerSampleTimers) {
  for (auto mode : {tdds::Mode::lockstep, tdds::Mode::realtime}) {
    const auto w = tdds::qos::local_control_writer(mode, 10ms, kLoop, 7);
    const auto r = tdds::qos::local_control_reader(mode, 10ms, kLoop);
    EXPECT_EQ(w.ownership().kind, fdds::EXCLUSIVE_OWNERSHIP_QOS);
    EXPECT_EQ(w.ownership_strength().value, 7u);
    EXPECT_EQ(r.ownership().kind, fdds::EXCLUSIVE_OWNERSHIP_QOS);
    for (const auto& l : {w.liveliness(), r.liveliness()}) {
      EXPECT_EQ(l.kind, fdds::AUTOMATIC_LIVELINESS_QOS);
      EXPECT_EQ(l.lease_duration, eprosima::fastrtps::c_TimeInfinite);
    }
    EXPECT_EQ(w.deadline().period, eprosima::fastrtps::c_TimeInfinite);
    EXPECT_EQ(r.deadline().period, eprosima::fastrtps::c_TimeInfinite);
  }
}

// Timers are load: no DDS deadline where the services detect a missed period
// themselves, and heartbeats spaced so that lockstep's KEEP_ALL history is still acked far ahead
// of its limit and a realtime reader can still ask for a lost sample the writer holds.
TEST(Qos, LoopTimersAreOnlyWhereTheyAreNeeded) {
  namespace q = tdds::qos;
  for (auto mode : {tdds::Mode::lockstep, tdds::Mode::realtime}) {
    for (const auto& w :
         {q::plant_state_writer(mode, 4ms, kLoop), q::membership_writer(mode, 4ms, kLoop), q::command_writer(mode, 4ms, kLoop)})
      EXPECT_EQ(w.deadline().period, eprosima::fastrtps::c_TimeInfinite);
    for (const auto& r :
         {q::plant_state_reader(mode, 4ms, kLoop), q::membership_reader(mode, 4ms, kLoop), q::command_reader(mode, 4ms, kLoop)})
      EXPECT_EQ(r.deadline().period, eprosima::fastrtps::c_TimeInfinite);
  }
  const auto hb = [](tdds::Mode m, tdds::Period p) {
    return q::plant_state_writer(m, p, kLoop).reliable_writer_qos().times.heartbeatPeriod;
  };
  EXPECT_EQ(hb(tdds::Mode::lockstep, {}), q::to_duration(100ms));
  EXPECT_EQ(hb(tdds::Mode::realtime, 4ms), q::to_duration(64ms));   // half of 32 periods of history
  EXPECT_EQ(hb(tdds::Mode::realtime, 1ms), q::to_duration(20ms));   // floor
  EXPECT_EQ(hb(tdds::Mode::realtime, 100ms), q::to_duration(100ms));  // ceiling
  EXPECT_EQ(q::local_control_writer(tdds::Mode::realtime, 4ms, kLoop, 1).reliable_writer_qos().times.heartbeatPeriod,
            q::to_duration(64ms));
}

// Realtime: the services' loop readers are best-effort (a reliable reader holds newer samples
// back until a lost one is repaired, docs/network.md), the writers reliable with at least
// kRepairWindow of samples, and the recorder's readers reliable whatever the loop's are. The
// common options --loop-reliability and --loop-depth choose the variant (CommonOptions::loop,
// passed to every loop-topic QoS function); lockstep ignores it.
TEST(Qos, RealtimeLoopReadersAreBestEffortAndTheWritersHoldTheRepairWindow) {
  namespace q = tdds::qos;
  const auto rt = tdds::Mode::realtime;
  for (const auto& r : {q::plant_state_reader(rt, 10ms, kLoop), q::membership_reader(rt, 10ms, kLoop),
                        q::command_reader(rt, 10ms, kLoop), q::local_control_reader(rt, 10ms, kLoop)}) {
    EXPECT_EQ(r.reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
    EXPECT_EQ(r.history().kind, fdds::KEEP_LAST_HISTORY_QOS);
    EXPECT_EQ(r.history().depth, 32);
  }
  EXPECT_EQ(q::plant_state_reader(tdds::Mode::lockstep, {}, kLoop).reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  // The failover's local-control readers need the heartbeats that carry an idle writer's
  // liveliness (Entities.AssertedLivelinessKeepsAnIdleLocalControlWriterAlive).
  EXPECT_EQ(q::local_control_reader(rt, 10ms, kLoop, q::Failover::on).reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  const auto rec = q::recorder_reader(q::plant_state_reader(rt, {}, kLoop));
  EXPECT_EQ(rec.reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(rec.history().kind, fdds::KEEP_ALL_HISTORY_QOS);
  // Writer depth: ceil(1 s / period), at least the readers' 32.
  const auto depth = [](tdds::Period p) {
    const auto w = q::plant_state_writer(tdds::Mode::realtime, p, kLoop);
    EXPECT_EQ(w.reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
    EXPECT_EQ(w.resource_limits().max_samples_per_instance, w.history().depth);
    return w.history().depth;
  };
  EXPECT_EQ(depth(10ms), 100);
  EXPECT_EQ(depth(4ms), 250);
  EXPECT_EQ(depth(3ms), 334);  // 333.3 rounded up
  EXPECT_EQ(depth(1ms), 1000);
  EXPECT_EQ(depth(100ms), 32);
  EXPECT_EQ(q::command_writer(rt, 1ms, kLoop).history().depth, 1000);
  EXPECT_EQ(q::local_control_writer(rt, 1ms, kLoop, 10).history().depth, 1000);

  // The common options' defaults are RealtimeLoop's.
  {
    CLI::App app;
    tdds::CommonOptions o;
    tdds::add_common_options(app, o);
    const char* argv[] = {"svc"};
    app.parse(1, const_cast<char**>(argv));
    EXPECT_EQ(o.loop.readers, kLoop.readers);
    EXPECT_EQ(o.loop.depth, kLoop.depth);
  }
  // The variant of the common options: reliable readers of 8 samples, heartbeat 4 periods.
  CLI::App app;
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  const char* argv[] = {"svc", "--loop-reliability", "reliable", "--loop-depth", "8"};
  app.parse(5, const_cast<char**>(argv));
  const q::RealtimeLoop& loop = o.loop;
  EXPECT_EQ(loop.readers, q::Reliability::reliable);
  EXPECT_EQ(loop.depth, 8);
  for (const auto& r : {q::plant_state_reader(rt, 10ms, loop), q::membership_reader(rt, 10ms, loop),
                        q::command_reader(rt, 10ms, loop), q::local_control_reader(rt, 10ms, loop)}) {
    EXPECT_EQ(r.reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
    EXPECT_EQ(r.history().depth, 8);
  }
  EXPECT_EQ(q::heartbeat_period(rt, 10ms, loop), 40ms);
  EXPECT_EQ(q::plant_state_writer(rt, 10ms, loop).reliable_writer_qos().times.heartbeatPeriod, q::to_duration(40ms));
  EXPECT_EQ(q::plant_state_writer(rt, 10ms, loop).history().depth, 100);
  EXPECT_EQ(q::realtime_writer_depth(100ms, loop), 10);
  EXPECT_EQ(q::plant_state_writer(rt, 100ms, loop).history().depth, 10);  // ceil(1 s / 100 ms) > 8
  EXPECT_EQ(q::plant_state_reader(tdds::Mode::lockstep, {}, loop).history().kind, fdds::KEEP_ALL_HISTORY_QOS);
  // Parsing changed nothing else: the defaults' QoS is still best-effort.
  EXPECT_EQ(q::plant_state_reader(rt, 10ms, kLoop).reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  // Bad values are refused by name.
  for (const char* bad : {"--loop-reliability=sometimes", "--loop-depth=0"}) {
    CLI::App a;
    tdds::CommonOptions oo;
    tdds::add_common_options(a, oo);
    const char* av[] = {"svc", bad};
    try {
      a.parse(2, const_cast<char**>(av));
      ADD_FAILURE() << bad << " was accepted";
    } catch (const CLI::ParseError& e) {
      EXPECT_NE(std::string(e.what()).find(std::string(bad).substr(2, std::string(bad).find('=') - 2)), std::string::npos)
          << bad << ": " << e.what();
    }
  }
  const q::RealtimeLoop empty{q::Reliability::reliable, 0};
  EXPECT_THROW(q::validate(empty), std::invalid_argument);
  EXPECT_THROW(q::plant_state_reader(rt, 10ms, empty), std::invalid_argument);
  EXPECT_THROW(q::plant_state_writer(rt, 10ms, empty), std::invalid_argument);
  EXPECT_THROW(q::parse_reliability("sometimes"), std::invalid_argument);
}

TEST(Qos, LockstepLoopTopicsAreReliableKeepAllVolatile) {
  auto w = tdds::qos::plant_state_writer(tdds::Mode::lockstep, {}, kLoop);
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
  tdds::qos::ParticipantSettings t{tdds::qos::participant_lease(tdds::Mode::lockstep), 2000ms};
  auto p = tdds::qos::participant("x", t);
  EXPECT_EQ(p.wire_protocol().builtin.discovery_config.leaseDuration, tdds::qos::to_duration(10000ms));
  EXPECT_EQ(p.wire_protocol().builtin.discovery_config.leaseDuration_announcementperiod,
            tdds::qos::to_duration(2000ms));
}

// Each service has its own participant id (its own ports), so services starting together never
// probe each other's shared-memory ports; everything else is outside that range. The ids follow
// the deployment's regions (ParticipantSettings::regions, from the model): here 4.
TEST(Qos, EveryServiceHasItsOwnParticipantIdAndOthersAreOutsideTheirRange) {
  std::set<int> ids;
  tdds::qos::ParticipantSettings four;
  four.regions = 4;
  for (const char* s : {"plant", "estimator", "mpc-worker-1", "mpc-worker-2", "mpc-worker-3", "mpc-worker-4",
                        "blender", "recorder"}) {
    const int id = tdds::qos::participant_id(std::string("tsmpc-") + s, 4);
    EXPECT_GE(id, 0) << s;
    EXPECT_LT(id, 8) << s;
    ids.insert(id);
    EXPECT_EQ(tdds::qos::participant(std::string("tsmpc-") + s, four).wire_protocol().participant_id, id);
  }
  EXPECT_EQ(ids.size(), 8u);
  EXPECT_EQ(tdds::qos::participant_id("tsmpc-blender", 4), 6);
  EXPECT_EQ(tdds::qos::participant_id("tsmpc-recorder", 4), 7);
  for (const char* other : {"tsmpcctl", "dds-bench", "tsmpc-mpc-worker-5", "tsmpc-injector"}) {
    const int id = tdds::qos::participant_id(other, 4);
    EXPECT_GE(id, 8) << other;
    EXPECT_LT(7400 + 250 * 232 + 11 + 2 * id, 65536) << other;  // a valid UDP port even at domain 232
  }
  tdds::qos::ParticipantSettings explicit_id;
  explicit_id.participant_id = 42;
  EXPECT_EQ(tdds::qos::participant("tsmpc-plant", explicit_id).wire_protocol().participant_id, 42);
}

// --participant-id's upper bound follows the domain: the largest id whose user unicast port
// (RTPS default mapping 7400 + 250 d + 11 + 2 id) is a port, and at most 119 (the next domain's
// ports start 250 above). Checked against that arithmetic for every domain the services accept.
TEST(Qos, MaxParticipantIdKeepsEveryPortValidOnEveryDomain) {
  for (int d = 0; d <= 232; ++d) {
    const int max_id = tdds::qos::max_participant_id(d);
    const auto port = [d](int id) { return 7400 + 250 * d + 11 + 2 * id; };
    EXPECT_LE(port(max_id), 65535) << "domain " << d;
    EXPECT_TRUE(max_id == 119 || port(max_id + 1) > 65535) << "domain " << d << ": " << max_id << " is not the largest";
    EXPECT_GE(max_id, 55) << "domain " << d << ": the extra participant ids (8..55) must fit";
  }
  EXPECT_EQ(tdds::qos::max_participant_id(0), 119);
  EXPECT_EQ(tdds::qos::max_participant_id(231), 119);
  EXPECT_EQ(tdds::qos::max_participant_id(232), 62);
}

// A domain's port files are its 250 ports' segments and named mutexes, nothing of the next
// domain; only the ones no process holds (open or mapped) are removed.
TEST(Shm, DomainPortFilesNobodyHoldsAreRemoved) {
  char tmpl[] = "/tmp/tsmpc-shm-XXXXXX";
  ASSERT_NE(::mkdtemp(tmpl), nullptr);
  const std::filesystem::path dir = tmpl;
  const int domain = 7, first = 7400 + 250 * domain;  // 9150
  auto touch = [&](const std::string& name) { std::ofstream(dir / name) << "x"; };
  touch("fastrtps_port" + std::to_string(first + 10));                        // killed owner's port
  touch("sem.fastrtps_port" + std::to_string(first + 10) + "_mutex");         // and its mutex
  touch("fastrtps_port" + std::to_string(first + 249));                       // last port of the domain
  touch("fastrtps_port" + std::to_string(first + 12));                        // held: mapped below
  touch("fastrtps_port" + std::to_string(first + 250));                       // the next domain's
  touch("fastrtps_0123456789abcdef");                                         // a segment, not a port
  const auto files = tdds::shm::domain_port_files(domain, dir);
  EXPECT_EQ(files.size(), 4u);
  const std::string held = (dir / ("fastrtps_port" + std::to_string(first + 12))).string();
  const int fd = ::open(held.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  void* map = ::mmap(nullptr, 1, PROT_READ, MAP_SHARED, fd, 0);
  ASSERT_NE(map, MAP_FAILED);
  ::close(fd);  // held through the mapping alone now
  EXPECT_EQ(tdds::shm::remove_unheld(files), 3);
  EXPECT_TRUE(std::filesystem::exists(held));
  EXPECT_TRUE(std::filesystem::exists(dir / ("fastrtps_port" + std::to_string(first + 250))));
  EXPECT_TRUE(std::filesystem::exists(dir / "fastrtps_0123456789abcdef"));
  EXPECT_FALSE(std::filesystem::exists(dir / ("fastrtps_port" + std::to_string(first + 10))));
  ::munmap(map, 1);
  EXPECT_EQ(tdds::shm::remove_unheld(tdds::shm::domain_port_files(domain, dir)), 1);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

// Data-sharing is off everywhere: Fast DDS 2.9 turns it on automatically for bounded types, and a
// late-joining TRANSIENT_LOCAL reader over data-sharing sometimes never got the writer's sample.
TEST(Qos, DataSharingIsOffOnEveryEndpoint) {
  namespace q = tdds::qos;
  for (auto mode : {tdds::Mode::lockstep, tdds::Mode::realtime}) {
    for (const auto& w : {q::plant_state_writer(mode, 10ms, kLoop), q::membership_writer(mode, 10ms, kLoop),
                          q::local_control_writer(mode, 10ms, kLoop, 1), q::command_writer(mode, 10ms, kLoop)})
      EXPECT_EQ(w.data_sharing().kind(), fdds::OFF);
    for (const auto& r : {q::plant_state_reader(mode, 10ms, kLoop), q::membership_reader(mode, 10ms, kLoop),
                          q::local_control_reader(mode, 10ms, kLoop), q::command_reader(mode, 10ms, kLoop)}) {
      EXPECT_EQ(r.data_sharing().kind(), fdds::OFF);
      EXPECT_EQ(q::recorder_reader(r).data_sharing().kind(), fdds::OFF);
    }
  }
  for (const auto& w : {q::controller_config_writer(), q::run_event_writer(), q::run_info_writer()})
    EXPECT_EQ(w.data_sharing().kind(), fdds::OFF);
  for (const auto& r : {q::controller_config_reader(), q::run_event_reader(), q::run_info_reader()}) {
    EXPECT_EQ(r.data_sharing().kind(), fdds::OFF);
    EXPECT_EQ(q::recorder_reader(r).data_sharing().kind(), fdds::OFF);
  }
}

TEST(Validate, RefusesNonFiniteAndOutOfRangeRegion) {
  const tdds::MessageSizes n{.states = 6, .inputs = 3, .outputs = 3, .premises = 2, .vertices = 4};
  tsmpc::msg::PlantState s;
  for (auto* v : {&s.x(), &s.x_prev(), &s.x_true()}) v->assign(6, 0.0);
  for (auto* v : {&s.u_prev(), &s.disturbance(), &s.y_des(), &s.y()}) v->assign(3, 0.0);
  EXPECT_FALSE(tdds::invalid(s, n));
  s.x()[3] = NAN;
  EXPECT_EQ(tdds::invalid(s, n), "non-finite x");
  s.x()[3] = 0.0;
  s.x_true()[5] = NAN;
  EXPECT_EQ(tdds::invalid(s, n), "non-finite x_true");
  s.x_true()[5] = 0.0;
  s.disturbance()[2] = -INFINITY;
  EXPECT_EQ(tdds::invalid(s, n), "non-finite disturbance");
  s.disturbance()[2] = 0.0;
  EXPECT_FALSE(tdds::invalid(s, n));
  tsmpc::msg::LocalControl l;
  l.u().assign(3, 0.0);
  l.du().assign(3, 0.0);
  l.region(0);
  EXPECT_EQ(tdds::invalid(l, n), "region 0 out of range 1..4");
  l.region(4);
  EXPECT_FALSE(tdds::invalid(l, n));
  l.region(5);
  EXPECT_EQ(tdds::invalid(l, n), "region 5 out of range 1..4");
  l.region(4);
  l.du()[0] = INFINITY;
  EXPECT_EQ(tdds::invalid(l, n), "non-finite du");
  EXPECT_FALSE(tdds::check_step(3, 3));
  EXPECT_TRUE(tdds::check_step(4, 3));
}

// Every vector of a loop sample holds exactly the model's values: a sample of another model (or a
// truncated one) is refused by field, with both sizes.
TEST(Validate, RefusesVectorsOfAnotherSizeThanTheModels) {
  const tdds::MessageSizes n{.states = 2, .inputs = 1, .outputs = 2, .premises = 1, .vertices = 2};
  tsmpc::msg::PlantState s;
  for (auto* v : {&s.x(), &s.x_prev(), &s.x_true(), &s.y_des(), &s.y()}) v->assign(2, 0.5);
  for (auto* v : {&s.u_prev(), &s.disturbance()}) v->assign(1, 0.5);
  EXPECT_FALSE(tdds::invalid(s, n));
  s.x_prev().push_back(0.0);
  EXPECT_EQ(tdds::invalid(s, n), "x_prev has 3 values, not the model's 2 states");
  s.x_prev().pop_back();
  s.y_des().clear();
  EXPECT_EQ(tdds::invalid(s, n), "y_des has 0 values, not the model's 2 outputs");

  tsmpc::msg::Membership m;
  m.theta({0.1});
  m.mu({0.25, 0.75});
  EXPECT_FALSE(tdds::invalid(m, n));
  m.mu({0.25, 0.25, 0.5});
  EXPECT_EQ(tdds::invalid(m, n), "mu has 3 values, not the model's 2 vertices");
  m.mu({0.25, 0.75});
  m.theta({0.1, 0.2});
  EXPECT_EQ(tdds::invalid(m, n), "theta has 2 values, not the model's 1 premises");

  tsmpc::msg::LocalControl l;
  l.region(2);
  l.u({1.0});
  l.du({1.0, 2.0});
  EXPECT_EQ(tdds::invalid(l, n), "du has 2 values, not the model's 1 inputs");
  l.region(3);
  EXPECT_EQ(tdds::invalid(l, n), "region 3 out of range 1..2");

  tsmpc::msg::Command c;
  c.u({0.0});
  c.regions_mask(0b11);
  EXPECT_FALSE(tdds::invalid(c, n));
  c.regions_mask(0b100);
  EXPECT_EQ(tdds::invalid(c, n), "regions_mask has bits beyond region 2");
  c.regions_mask(~std::uint64_t{0});
  EXPECT_FALSE(tdds::invalid(c, {.states = 2, .inputs = 1, .outputs = 2, .premises = 6, .vertices = 64}))
      << "64 vertices use every bit";
  c.u({});
  c.regions_mask(1);
  EXPECT_EQ(tdds::invalid(c, n), "u has 0 values, not the model's 1 inputs");
}

TEST(Entities, EveryTopicQosCreatesEndpointsAndASampleRoundTrips) {
  auto part = tdds::Participant::create(231, "test-dds");
  for (auto mode : {tdds::Mode::lockstep, tdds::Mode::realtime}) {
    tdds::Writer<tsmpc::msg::LocalControl> w(part, tdds::qos::local_control_writer(mode, 10ms, kLoop, 1));
    tdds::Reader<tsmpc::msg::LocalControl> r(part, tdds::qos::local_control_reader(mode, 10ms, kLoop));
    tdds::Reader<tsmpc::msg::LocalControl> rr(part,
                                              tdds::qos::recorder_reader(tdds::qos::local_control_reader(mode, 10ms, kLoop)));
    tdds::Writer<tsmpc::msg::PlantState> sw(part, tdds::qos::plant_state_writer(mode, 10ms, kLoop));
    tdds::Reader<tsmpc::msg::PlantState> sr(part, tdds::qos::plant_state_reader(mode, 10ms, kLoop));
    tdds::Writer<tsmpc::msg::Membership> mw(part, tdds::qos::membership_writer(mode, 10ms, kLoop));
    tdds::Writer<tsmpc::msg::Command> cw(part, tdds::qos::command_writer(mode, 10ms, kLoop));
    tdds::Reader<tsmpc::msg::Command> cr(part, tdds::qos::command_reader(mode, 10ms, kLoop));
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

// A start-up wait on a writer's matched condition must not spin: Fast DDS 2.9 keeps the condition
// triggered after a match until the status is read, also when a listener saw the match (the
// count matched_in_deployment() keeps). Waiting again after consume_matched_status times out.
TEST(Entities, AConsumedMatchedStatusNoLongerWakesAWait) {
  auto part = tdds::Participant::create(83, "test-dds-matched");
  tdds::Writer<tsmpc::msg::Command> w(part, tdds::qos::command_writer(tdds::Mode::lockstep, {}, kLoop));
  tdds::Waiter ws;
  ws.attach(w.condition(fdds::StatusMask::publication_matched()));
  EXPECT_TRUE(ws.wait(50ms).empty()) << "nothing matched yet";
  tdds::Reader<tsmpc::msg::Command> r(part, tdds::qos::command_reader(tdds::Mode::lockstep, {}, kLoop));
  while (w.matched_in_deployment() < 1) ASSERT_FALSE(ws.wait(5s).empty()) << "the reader never matched";
  // The listener's count does not read the status: the condition stays set, the wait returns at once.
  const auto again = ws.wait(5s);
  ASSERT_EQ(again.size(), 1u);
  tdds::consume_matched_status(*again.front());
  EXPECT_TRUE(ws.wait(100ms).empty()) << "a consumed matched status woke the wait again";
  EXPECT_EQ(w.matched(), 1);
}

// MatchedReaders follows each reader by its own events, not by the status's count change: the
// service thread may have read (and reset) the change before the listener ran (Fast DDS 2.9.1
// calls the listener without the writer's lock), so a match can come with a change of 0.
TEST(Entities, MatchedReadersFollowEachReaderEvenWhenTheChangeWasReadFirst) {
  tdds::MatchedReaders m;
  const auto reader = [](uint8_t participant, uint8_t entity) {
    tdds::Guid g;
    g.guidPrefix.value[0] = participant;
    g.entityId.value[3] = entity;
    return g;
  };
  fdds::PublicationMatchedStatus st;
  const auto event = [&](const tdds::Guid& g, int change) {
    st.last_subscription_handle = fdds::InstanceHandle_t(g);
    st.current_count_change = change;
    m.on_publication_matched(nullptr, st);
  };
  event(reader(1, 1), 1);
  event(reader(2, 1), 0);  // its change read by the service thread first
  event(reader(3, 1), 1);
  event(reader(3, 2), 0);
  ASSERT_EQ(m.participants().size(), 4u);
  event(reader(2, 1), 0);  // gone, its change read first too
  event(reader(1, 1), -1);
  const auto left = m.participants();
  ASSERT_EQ(left.size(), 2u);
  EXPECT_EQ(left[0], reader(3, 1).guidPrefix);
  EXPECT_EQ(left[1], reader(3, 2).guidPrefix);
  event(reader(2, 1), 0);  // matched again
  EXPECT_EQ(m.participants().size(), 3u);
}

// Fast DDS 2.9.1 can hang for ever deleting a reliable writer that still has unacknowledged
// samples: its destructor releases the history's changes without the writer's lock
// (RTPSWriter::deinit) while the events thread's periodic heartbeat walks that history
// (StatefulWriter::add_gaps_for_holes_in_history_ then loops on a released change; fixed upstream
// after 2.9.1, eProsima/Fast-DDS#4076). Writer's destructor empties the history under that lock
// first. Here the reader is in another process (tsmpc_foreign, reliable), stopped (SIGSTOP) so that
// it acknowledges nothing, and the heartbeat period is 20 us: 40 writers each write 100 states and
// are deleted. A hang is the failure (reported after 60 s; the process then exits).
TEST(Entities, DeletingAWriterWithUnacknowledgedSamplesNeverHangs) {
  constexpr int d = 81;
  tsmpc::proc::Options o;
  o.argv = {TSMPC_FOREIGN, "--domain", std::to_string(d), "--max-seconds", "120"};
  o.out = o.err = tsmpc::proc::Stream::null();
  o.group = tsmpc::proc::Group::own_group;
  o.parent_death_signal = SIGKILL;
  auto foreign = tsmpc::proc::Child::spawn(o);
  auto part = tdds::Participant::create(d, "test-dds-delete");
  auto q = tdds::qos::plant_state_writer(tdds::Mode::lockstep, {}, kLoop);
  q.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 20000);
  const auto matched = [&](tdds::Writer<tsmpc::msg::PlantState>& w) {
    tdds::Waiter m;
    m.attach(w.condition(fdds::StatusMask::publication_matched()));
    while (w.matched() < 1)
      if (m.wait(30s).empty()) return false;
    return true;
  };
  {
    tdds::Writer<tsmpc::msg::PlantState> first(part, q);
    ASSERT_TRUE(matched(first)) << "the foreign reader never matched";
  }
  ASSERT_TRUE(foreign.signal(SIGSTOP));
  std::promise<int> done;
  auto finished = done.get_future();
  std::thread t([&] {
    int deleted = 0;
    for (int i = 0; i < 40; ++i) {
      tdds::Writer<tsmpc::msg::PlantState> w(part, q);
      if (!matched(w)) break;  // the stopped reader is known: it matches at once on this side
      tsmpc::msg::PlantState s;
      for (uint32_t k = 0; k < 1000; ++k) {
        s.step(k);
        w.write(s);
      }
      ++deleted;  // at the end of this scope
    }
    done.set_value(deleted);
  });
  if (finished.wait_for(60s) != std::future_status::ready) {
    std::fprintf(stderr, "Entities.DeletingAWriterWithUnacknowledgedSamplesNeverHangs: a writer's deletion hung\n");
    foreign.signal_group(SIGKILL);
    std::_Exit(1);
  }
  t.join();
  EXPECT_EQ(finished.get(), 40) << "a writer did not match the stopped reader";
  foreign.signal(SIGCONT);
  const auto e = foreign.terminate(std::chrono::milliseconds(5000));
  (void)e;
}

// Reader::on_data: the handler runs (under the service's lock) for arriving samples and takes
// them itself; an exception in it never reaches the middleware's thread but the service thread
// (failed() + rethrow_if_failed); after stop() the handler never runs again.
TEST(Entities, DataCallbackHandlesSamplesReportsItsExceptionAndStops) {
  auto part = tdds::Participant::create(89, "test-dds-callback");
  const auto mode = tdds::Mode::lockstep;
  tdds::Writer<tsmpc::msg::PlantState> w(part, tdds::qos::plant_state_writer(mode, {}, kLoop));
  tdds::Reader<tsmpc::msg::PlantState> r(part, tdds::qos::plant_state_reader(mode, {}, kLoop));
  tdds::Reader<tsmpc::msg::PlantState> r2(part, tdds::qos::plant_state_reader(mode, {}, kLoop));
  std::mutex lock;
  fdds::GuardCondition progressed;
  std::vector<uint32_t> seen, seen2;
  auto hot = r.on_data(lock, [&] {
    tsmpc::msg::PlantState s;
    while (r.take(s)) {
      if (s.step() == 3) throw std::runtime_error("handler failed at step 3");
      seen.push_back(s.step());
    }
    progressed.set_trigger_value(true);
  });
  auto hot2 = r2.on_data(lock, [&] {
    tsmpc::msg::PlantState s;
    while (r2.take(s)) seen2.push_back(s.step());
    progressed.set_trigger_value(true);
  });
  EXPECT_THROW((void)r.on_data(lock, [] {}), tdds::DdsError);  // one handler per reader
  {
    tdds::Waiter m;
    m.attach(w.condition(fdds::StatusMask::publication_matched()));
    while (w.matched() < 2) ASSERT_FALSE(m.wait(5s).empty());
  }
  tdds::Waiter ws;
  ws.attach(progressed);
  ws.attach(hot.failed());
  auto wait_until = [&](auto pred) {
    for (;;) {
      {
        std::lock_guard g(lock);
        if (pred()) return true;
      }
      if (ws.wait(5s).empty()) return false;
      progressed.set_trigger_value(false);
    }
  };
  tsmpc::msg::PlantState s;
  for (uint32_t k = 0; k < 3; ++k) {
    s.step(k);
    ASSERT_TRUE(w.write(s));
  }
  ASSERT_TRUE(wait_until([&] { return seen.size() == 3 && seen2.size() == 3; }));
  EXPECT_EQ(seen, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(seen2, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_NO_THROW(hot.rethrow_if_failed());

  // r2's handler stops; its reader then keeps what arrives (the service thread may take it).
  hot2.stop();
  auto& c2 = r2.condition(fdds::StatusMask::data_available());
  tdds::Waiter w2;
  w2.attach(c2);
  s.step(3);
  ASSERT_TRUE(w.write(s));  // r's handler throws on it
  ASSERT_FALSE(ws.wait(5s).empty());
  ASSERT_TRUE(hot.failed().get_trigger_value());
  EXPECT_THROW(hot.rethrow_if_failed(), std::runtime_error);
  tsmpc::msg::PlantState got;
  bool taken = r2.take(got);
  for (int i = 0; i < 10 && !taken; ++i) {
    w2.wait(1s);
    taken = r2.take(got);
  }
  ASSERT_TRUE(taken);
  EXPECT_EQ(got.step(), 3u);
  std::lock_guard g(lock);
  EXPECT_EQ(seen2.size(), 3u);  // the stopped handler did not run
  EXPECT_EQ(seen.size(), 3u);   // nor did the failed one
}

// Per-step diagnostics go to run_diagnostic (read by the recorder only), control events to
// run_event (read by every service): a deadline miss never reaches a service's event reader.
// An idle worker keeps its local-control writer alive with assert_liveliness() alone (no
// sample): Fast DDS sends a heartbeat with the liveliness flag, and the reader's lease is
// renewed; once the assertions stop, the writer is reported not alive within the lease. This is
// what keeps the live controllers owning their regions while a lockstep failover pauses the loop.
TEST(Entities, AssertedLivelinessKeepsAnIdleLocalControlWriterAlive) {
  const auto period = 100ms;  // realtime QoS: lease 1.5 periods = 150 ms
  auto wp = tdds::Participant::create(87, "test-dds-liveliness-writer");
  auto rp = tdds::Participant::create(87, "test-dds-liveliness-reader");
  tdds::Writer<tsmpc::msg::LocalControl> w(
      wp, tdds::qos::local_control_writer(tdds::Mode::realtime, period, kLoop, 10, tdds::qos::Failover::on));
  tdds::Reader<tsmpc::msg::LocalControl> r(
      rp, tdds::qos::local_control_reader(tdds::Mode::realtime, period, kLoop, tdds::qos::Failover::on));
  auto liveliness = [&] {
    fdds::LivelinessChangedStatus st;
    r.get()->get_liveliness_changed_status(st);
    return st;
  };
  {
    tdds::Waiter m;
    m.attach(w.condition(fdds::StatusMask::publication_matched()));
    while (w.matched() < 1) ASSERT_FALSE(m.wait(5s).empty());
  }
  tsmpc::msg::LocalControl l;
  l.region(1);
  l.controller_id("test");
  ASSERT_TRUE(w.write(l));
  {
    tdds::Waiter m;
    m.attach(r.condition(fdds::StatusMask::liveliness_changed()));
    while (liveliness().alive_count < 1) ASSERT_FALSE(m.wait(5s).empty());
  }
  // Six leases without a sample, asserted every 30 ms (the stimulus under test, not a wait).
  for (int i = 0; i < 30; ++i) {
    w.assert_liveliness();
    std::this_thread::sleep_for(30ms);
  }
  EXPECT_EQ(liveliness().not_alive_count, 0) << "an asserting writer was reported not alive";
  EXPECT_EQ(liveliness().alive_count, 1);
  // No more assertions: lost within the lease (bounded wait on the status event).
  tdds::Waiter m;
  m.attach(r.condition(fdds::StatusMask::liveliness_changed()));
  const auto give_up = std::chrono::steady_clock::now() + 5s;
  while (liveliness().alive_count != 0 && std::chrono::steady_clock::now() < give_up) (void)m.wait(1s);
  EXPECT_EQ(liveliness().alive_count, 0) << "a silent writer stayed alive";
}

TEST(Entities, DiagnosticEventsGoToTheirOwnTopicAndControlEventsStayOnRunEvent) {
  using K = tsmpc::msg::RunEventKind;
  for (K k : {K::EVENT_DEADLINE_MISS, K::EVENT_LATE_SAMPLE, K::EVENT_REFUSED_MESSAGE, K::EVENT_OUTSIDE_REGION,
              K::EVENT_DEGRADED})
    EXPECT_TRUE(tdds::is_diagnostic(k)) << tdds::to_string(k);
  for (K k : {K::EVENT_START, K::EVENT_STOP, K::EVENT_READY, K::EVENT_FAULT, K::EVENT_CONTROLLER_CHANGE})
    EXPECT_FALSE(tdds::is_diagnostic(k)) << tdds::to_string(k);

  tdds::ShutdownSignal sig;
  tdds::CommonOptions o;
  o.domain = 88;
  tdds::ServiceContext ctx("test-events", o, sig);
  auto part = tdds::Participant::create(88, "test-events-reader");
  tdds::Reader<tsmpc::msg::RunEvent> control(part, tdds::qos::run_event_reader());
  tdds::Reader<tsmpc::msg::RunEvent> diag(part, tdds::qos::run_event_reader(), tdds::topic::run_diagnostic);
  tdds::Waiter m;
  m.attach(control.condition(fdds::StatusMask::subscription_matched()));
  m.attach(diag.condition(fdds::StatusMask::subscription_matched()));
  while (control.matched() < 1 || diag.matched() < 1) ASSERT_FALSE(m.wait(5s).empty());
  ctx.event(K::EVENT_DEADLINE_MISS, 5, "miss");
  ctx.event(K::EVENT_FAULT, 6, "fault");
  ctx.event(K::EVENT_STOP, 7, "stop");  // waits until the miss is acked

  std::vector<tsmpc::msg::RunEvent> got_control, got_diag;
  tdds::Waiter d;
  d.attach(control.condition(fdds::StatusMask::data_available()));
  d.attach(diag.condition(fdds::StatusMask::data_available()));
  for (int i = 0; i < 50 && (got_control.size() < 2 || got_diag.size() < 1); ++i) {
    tsmpc::msg::RunEvent e;
    while (control.take(e)) got_control.push_back(e);
    while (diag.take(e)) got_diag.push_back(e);
    if (got_control.size() < 2 || got_diag.size() < 1) d.wait(200ms);
  }
  ASSERT_EQ(got_diag.size(), 1u);
  EXPECT_EQ(got_diag[0].kind(), K::EVENT_DEADLINE_MISS);
  EXPECT_EQ(got_diag[0].step(), 5u);
  ASSERT_EQ(got_control.size(), 2u);
  EXPECT_EQ(got_control[0].kind(), K::EVENT_FAULT);
  EXPECT_EQ(got_control[1].kind(), K::EVENT_STOP);
}

// ---- Admission (admission.hpp) and the closed default (qos::network_exposure) ----

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

#include <tsmpc/dds/admission.hpp>

namespace adm = tsmpc::dds::admission;

TEST(Admission, AnnouncementRoundTripsAndOtherUserDataIsNoAnnouncement) {
  const adm::Announcement a{"mpc-worker-3", "launch-42"};
  const auto bytes = adm::encode(a);
  EXPECT_EQ(std::string(bytes.begin(), bytes.end()), "tsmpc/1 service=mpc-worker-3 deployment=launch-42");
  ASSERT_TRUE(adm::decode(bytes));
  EXPECT_EQ(*adm::decode(bytes), a);
  const adm::Announcement empty_deployment{"plant", ""};
  EXPECT_EQ(*adm::decode(adm::encode(empty_deployment)), empty_deployment);
  const std::string other = "some vendor's user data";
  EXPECT_FALSE(adm::decode(std::vector<uint8_t>(other.begin(), other.end())));
  EXPECT_FALSE(adm::decode({}));
  const std::string no_service = "tsmpc/1 deployment=x";
  EXPECT_FALSE(adm::decode(std::vector<uint8_t>(no_service.begin(), no_service.end())));
  // The service is the participant name without "tsmpc-".
  EXPECT_EQ(adm::own("tsmpc-blender", "").service, "blender");
  EXPECT_EQ(adm::own("observer", "").service, "observer");
  EXPECT_EQ(adm::own("tsmpc-blender", "d7").deployment, "d7");
}

TEST(Admission, EachLoopTopicObeysOnlyItsServiceOfItsDeployment) {
  using V = adm::Verdict;
  auto judge = [](const char* topic, int region, std::optional<adm::Announcement> a) {
    return adm::judge(topic, region, a, "d1");
  };
  const std::vector<std::pair<const char*, std::string>> writer_of = {
      {tdds::topic::plant_state, "plant"}, {tdds::topic::membership, "estimator"}, {tdds::topic::command, "blender"}};
  for (const auto& [topic, service] : writer_of) {
    EXPECT_EQ(judge(topic, 0, adm::Announcement{service, "d1"}), V::admitted) << topic;
    EXPECT_EQ(judge(topic, 0, adm::Announcement{service, "d2"}), V::other_deployment) << topic;
    EXPECT_EQ(judge(topic, 0, std::nullopt), V::not_announced) << topic;
    for (const char* other : {"plant", "estimator", "blender", "recorder", "mpc-worker-1", "tsmpcctl-7"})
      if (other != service) {
        EXPECT_EQ(judge(topic, 0, adm::Announcement{other, "d1"}), V::wrong_service) << topic << " " << other;
      }
  }
  for (int r = 1; r <= 4; ++r) {
    const std::string mine = "mpc-worker-" + std::to_string(r);
    EXPECT_EQ(judge(tdds::topic::local_control, r, adm::Announcement{mine, "d1"}), V::admitted);
    EXPECT_EQ(judge(tdds::topic::local_control, r % 4 + 1, adm::Announcement{mine, "d1"}), V::wrong_region);
    EXPECT_EQ(judge(tdds::topic::local_control, 0, adm::Announcement{mine, "d1"}), V::admitted);  // discovery
  }
  // Names are judged for any model (regions 1..64, two digits too): another region's worker is
  // the wrong one; a region beyond 64 is left to validation (the sample is refused as invalid),
  // but only from a worker.
  EXPECT_EQ(judge(tdds::topic::local_control, 16, adm::Announcement{"mpc-worker-16", "d1"}), V::admitted);
  EXPECT_EQ(judge(tdds::topic::local_control, 7, adm::Announcement{"mpc-worker-1", "d1"}), V::wrong_region);
  EXPECT_EQ(judge(tdds::topic::local_control, 1, adm::Announcement{"mpc-worker-9", "d1"}), V::wrong_region);
  EXPECT_EQ(judge(tdds::topic::local_control, 65, adm::Announcement{"mpc-worker-1", "d1"}), V::admitted);
  EXPECT_EQ(judge(tdds::topic::local_control, 1, adm::Announcement{"blender", "d1"}), V::wrong_service);
  EXPECT_EQ(judge(tdds::topic::local_control, 1, adm::Announcement{"mpc-worker-65", "d1"}), V::wrong_service);
  // Other topics are not the loop's: anyone may write them (their contents are checked).
  for (const char* t : {tdds::topic::run_event, tdds::topic::admin_request, tdds::topic::run_info})
    EXPECT_EQ(judge(t, 0, std::nullopt), V::admitted) << t;
}

TEST(Qos, DefaultTransportsKeepEverythingOnThisHost) {
  ::unsetenv("FASTRTPS_DEFAULT_PROFILES_FILE");
  ::unsetenv("ROS_DISCOVERY_SERVER");
  const auto q = tdds::qos::participant("tsmpc-plant");
  EXPECT_FALSE(tdds::qos::network_exposure(q)) << *tdds::qos::network_exposure(q);
  EXPECT_FALSE(q.transport().use_builtin_transports);
  ASSERT_EQ(q.transport().user_transports.size(), 2u);
  EXPECT_TRUE(std::dynamic_pointer_cast<eprosima::fastdds::rtps::SharedMemTransportDescriptor>(q.transport().user_transports[0]));
  const auto udp = std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(q.transport().user_transports[1]);
  ASSERT_TRUE(udp);
  EXPECT_EQ(udp->interfaceWhiteList, std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(udp->maxInitialPeersRange, tdds::qos::kLocalParticipantIds);
  const auto& b = q.wire_protocol().builtin;
  EXPECT_TRUE(b.metatrafficMulticastLocatorList.empty());
  ASSERT_EQ(b.metatrafficUnicastLocatorList.size(), 1u);
  ASSERT_EQ(b.initialPeersList.size(), 1u);
  for (const auto& l : {*b.metatrafficUnicastLocatorList.begin(), *b.initialPeersList.begin()})
    EXPECT_EQ(eprosima::fastrtps::rtps::IPLocator::toIPv4string(l), "127.0.0.1");
  // Every extra participant id is among the announced ones.
  for (int i = 0; i < 200; ++i) EXPECT_LT(tdds::qos::extra_participant_id(), static_cast<int>(tdds::qos::kLocalParticipantIds));
  // The USER_DATA announces the service.
  const auto& ud = q.user_data().getValue();
  ASSERT_TRUE(adm::decode(std::vector<uint8_t>(ud.begin(), ud.end())));
  EXPECT_EQ(adm::decode(std::vector<uint8_t>(ud.begin(), ud.end()))->service, "plant");
}

TEST(Qos, NetworkProfileIsRefusedWithoutSecurityOrAnExplicitInsecureNetwork) {
  ASSERT_EQ(fdds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(
                std::string(TSMPC_SOURCE_DIR) + "/deploy/fastdds/udp.xml"),
            eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK);
  const auto q = tdds::qos::participant("tsmpc-plant");
  ASSERT_TRUE(tdds::qos::network_exposure(q));
  EXPECT_NE(tdds::qos::network_exposure(q)->find("white-list"), std::string::npos) << *tdds::qos::network_exposure(q);
  try {
    tdds::Participant::create(86, "tsmpc-test-exposed");
    FAIL() << "an exposed participant was created";
  } catch (const tdds::NetworkExposureError& e) {
    EXPECT_NE(std::string(e.what()).find("--insecure-network"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("TSMPC_SECURITY_DIR"), std::string::npos) << e.what();
  }
  // (Creating the exposed participant with trust.insecure_network would put its multicast on this
  // machine's real interfaces; that path runs in the Multihost tests, inside their private
  // namespaces, where every service records its insecure_network event.)
}

// The environment reaches the participant only through the command line (add_common_options):
// TSMPC_INSECURE_NETWORK allows the exposure with "1" only, "0" and "" do not, anything else is
// refused with a message naming the variable; TSMPC_DEPLOYMENT and TSMPC_SECURITY_DIR become the
// settings' token and directory, and an option on the command line wins over its variable.
TEST(Qos, EnvironmentBecomesSettingsOnlyThroughTheCommandLine) {
  struct Parsed {
    bool ok;
    tdds::CommonOptions o;
    std::string error;
  };
  auto parse = [](std::vector<std::string> args) {
    CLI::App app;
    Parsed p{true, {}, {}};
    tdds::add_common_options(app, p.o);
    std::vector<const char*> argv{"svc"};
    for (auto& a : args) argv.push_back(a.c_str());
    try {
      app.parse(static_cast<int>(argv.size()), const_cast<char**>(argv.data()));
    } catch (const CLI::ParseError& e) {
      p.ok = false;
      p.error = e.what();
    }
    return p;
  };
  for (const char* v : {"0", ""}) {
    ::setenv("TSMPC_INSECURE_NETWORK", v, 1);
    const auto p = parse({});
    EXPECT_TRUE(p.ok) << p.error;
    EXPECT_FALSE(p.o.trust.insecure_network) << "'" << v << "'";
  }
  ::setenv("TSMPC_INSECURE_NETWORK", "1", 1);
  EXPECT_TRUE(parse({}).o.trust.insecure_network);
  ::setenv("TSMPC_INSECURE_NETWORK", "yes", 1);
  const auto bad = parse({});
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.error.find("TSMPC_INSECURE_NETWORK"), std::string::npos) << bad.error;
  ::unsetenv("TSMPC_INSECURE_NETWORK");
  EXPECT_FALSE(parse({}).o.trust.insecure_network);
  EXPECT_TRUE(parse({"--insecure-network"}).o.trust.insecure_network);

  ::setenv("TSMPC_DEPLOYMENT", "from-env", 1);
  ::setenv("TSMPC_SECURITY_DIR", "/nonexistent/sec", 1);
  EXPECT_EQ(parse({}).o.trust.deployment, "from-env");
  EXPECT_EQ(parse({}).o.trust.security_dir, "/nonexistent/sec");
  EXPECT_EQ(parse({"--deployment", "given"}).o.trust.deployment, "given");
  ::unsetenv("TSMPC_DEPLOYMENT");
  ::unsetenv("TSMPC_SECURITY_DIR");
  EXPECT_EQ(parse({}).o.trust.deployment, "");
  EXPECT_EQ(parse({}).o.trust.security_dir, "");
  // Every variable of the one place names an option that exists.
  for (const auto& e : tdds::kEnvironmentOptions) EXPECT_STREQ(tdds::environment_variable(e.option), e.variable);

  // The participant's announcement carries the settings' token, whatever the environment says.
  ::setenv("TSMPC_DEPLOYMENT", "ignored", 1);
  tdds::qos::ParticipantSettings s;
  s.trust.deployment = "explicit";
  const auto q = tdds::qos::participant("tsmpc-plant", s);
  const auto& ud = q.user_data().getValue();
  ::unsetenv("TSMPC_DEPLOYMENT");
  const auto a = adm::decode(std::vector<uint8_t>(ud.begin(), ud.end()));
  ASSERT_TRUE(a);
  EXPECT_EQ(a->deployment, "explicit");
}

TEST(Qos, UdpLoopbackProfileIsClosedToTheNetwork) {
  ASSERT_EQ(fdds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(
                std::string(TSMPC_SOURCE_DIR) + "/deploy/fastdds/udp-loopback.xml"),
            eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK);
  const auto q = tdds::qos::participant("tsmpc-plant");
  EXPECT_FALSE(q.transport().use_builtin_transports);
  EXPECT_FALSE(tdds::qos::network_exposure(q)) << *tdds::qos::network_exposure(q);
  EXPECT_TRUE(q.wire_protocol().builtin.metatrafficMulticastLocatorList.empty());
}

#include <condition_variable>

// Two real participants in this process and three unwelcome ones: a loop reader takes only the
// expected service's samples, counts the others, reports each unwelcome writer once (at
// discovery when its participant is not the service, at its first sample when it is a second,
// unbound one), and once bound obeys only the participant it is bound to.
TEST(Entities, LoopReaderObeysOnlyTheExpectedWriterAndReportsEveryOtherOnce) {
  constexpr int d = 84;
  auto settings = [] {
    tdds::qos::ParticipantSettings s;
    s.participant_id = tdds::qos::extra_participant_id();
    return s;
  };
  auto reader_p = tdds::Participant::create(d, "tsmpc-estimator", settings());
  std::mutex m;
  std::condition_variable cv;
  std::vector<tdds::Intrusion> seen;
  reader_p->set_intrusion_sink([&](const tdds::Intrusion& i) {
    std::lock_guard g(m);
    seen.push_back(i);
    cv.notify_all();
  });
  const auto mode = tdds::Mode::lockstep;
  tdds::Reader<tsmpc::msg::PlantState> r(reader_p, tdds::qos::plant_state_reader(mode, {}, kLoop));
  auto plant = tdds::Participant::create(d, "tsmpc-plant", settings());
  auto stranger = tdds::Participant::create(d, "stranger", settings());
  auto impostor = tdds::Participant::create(d, "tsmpc-plant", settings());
  auto another = settings();
  another.trust.deployment = "another";
  auto other = tdds::Participant::create(d, "tsmpc-plant", another);
  tdds::Writer<tsmpc::msg::PlantState> wp(plant, tdds::qos::plant_state_writer(mode, {}, kLoop));
  tdds::Writer<tsmpc::msg::PlantState> ws(stranger, tdds::qos::plant_state_writer(mode, {}, kLoop));
  tdds::Writer<tsmpc::msg::PlantState> wi(impostor, tdds::qos::plant_state_writer(mode, {}, kLoop));
  tdds::Writer<tsmpc::msg::PlantState> wo(other, tdds::qos::plant_state_writer(mode, {}, kLoop));
  // Both sides matched (a VOLATILE sample written before its writer matched the reader is lost).
  for (auto* w : {&wp, &ws, &wi, &wo}) {
    tdds::Waiter wait;
    wait.attach(w->condition(fdds::StatusMask::publication_matched()));
    while (w->matched() < 1) ASSERT_FALSE(wait.wait(10s).empty()) << "a writer never matched the reader";
  }
  auto guid = [](const tdds::Writer<tsmpc::msg::PlantState>& w) {
    std::ostringstream s;
    s << w.get()->guid();
    return s.str();
  };
  auto state = [](uint32_t step) {
    tsmpc::msg::PlantState s;
    s.step(step);
    return s;
  };
  // Takes until a sample of `step` from the plant arrived and `foreign` were refused.
  auto take_until = [&](uint32_t step, uint64_t foreign) {
    tdds::Waiter w;
    w.attach(r.condition(fdds::StatusMask::data_available()));
    bool got = false;
    for (auto until = std::chrono::steady_clock::now() + 10s; std::chrono::steady_clock::now() < until;) {
      tsmpc::msg::PlantState s;
      while (r.take(s)) {
        EXPECT_EQ(s.step(), step) << "a sample not from the plant was taken";
        got = got || s.step() == step;
      }
      if (got && r.foreign() >= foreign) return true;
      w.wait(1s);
    }
    return false;
  };
  ASSERT_TRUE(ws.write(state(100)));  // a stranger: refused
  ASSERT_TRUE(wo.write(state(101)));  // a plant of another deployment: refused
  ASSERT_TRUE(wp.write(state(0)));
  ASSERT_TRUE(take_until(0, 2));
  r.bind_to_last_writer();  // the plant of the first valid state
  ASSERT_TRUE(wi.write(state(102)));  // a second plant, not the one bound: refused
  ASSERT_TRUE(wp.write(state(1)));
  ASSERT_TRUE(take_until(1, 3));
  ASSERT_TRUE(ws.write(state(103)));  // reported once already
  ASSERT_TRUE(wp.write(state(2)));
  ASSERT_TRUE(take_until(2, 4));
  EXPECT_EQ(r.foreign(), 4u);
  std::unique_lock lock(m);
  ASSERT_TRUE(cv.wait_for(lock, 10s, [&] { return seen.size() >= 3; }));
  EXPECT_EQ(seen.size(), 3u);
  std::map<std::string, tdds::admission::Verdict> by_writer;
  for (const auto& i : seen) {
    EXPECT_EQ(i.topic, tdds::topic::plant_state);
    EXPECT_TRUE(by_writer.emplace(i.writer, i.verdict).second) << "reported twice: " << i.text();
  }
  EXPECT_EQ(by_writer[guid(ws)], tdds::admission::Verdict::wrong_service);  // it announces "stranger"
  EXPECT_EQ(by_writer[guid(wo)], tdds::admission::Verdict::other_deployment);
  EXPECT_EQ(by_writer[guid(wi)], tdds::admission::Verdict::not_bound);
  EXPECT_EQ(by_writer.count(guid(wp)), 0u);
  for (const auto& i : seen)
    if (i.writer == guid(ws)) {
      EXPECT_EQ(i.participant, "stranger") << i.text();
    }
}

// A reader of another deployment matches a writer like any other (DDS matches on topic and QoS),
// but a start-up never counts it: the plant once started a run with a foreign state reader in
// the count while a worker's reader was not yet matched on its side, and that worker never got
// state 0 (VOLATILE).
TEST(Entities, StartUpCountsOnlyTheReadersOfItsOwnDeployment) {
  constexpr int d = 85;
  auto settings = [] {
    tdds::qos::ParticipantSettings s;
    s.participant_id = tdds::qos::extra_participant_id();
    return s;
  };
  const auto mode = tdds::Mode::lockstep;
  auto plant = tdds::Participant::create(d, "tsmpc-plant", settings());
  tdds::Writer<tsmpc::msg::PlantState> w(plant, tdds::qos::plant_state_writer(mode, {}, kLoop));
  auto another = settings();
  another.trust.deployment = "another";
  auto foreign = tdds::Participant::create(d, "tsmpc-estimator", another);
  tdds::Reader<tsmpc::msg::PlantState> rf(foreign, tdds::qos::plant_state_reader(mode, {}, kLoop));
  tdds::Waiter wait;
  wait.attach(w.condition(fdds::StatusMask::publication_matched()));
  while (w.matched_participants().size() < 1) ASSERT_FALSE(wait.wait(10s).empty()) << "the foreign reader never matched";
  EXPECT_EQ(w.matched(), 1);
  EXPECT_EQ(w.matched_in_deployment(), 0) << "a reader of another deployment was counted";

  auto ours = tdds::Participant::create(d, "tsmpc-estimator", settings());
  tdds::Reader<tsmpc::msg::PlantState> ro(ours, tdds::qos::plant_state_reader(mode, {}, kLoop));
  tdds::Reader<tsmpc::msg::PlantState> own(plant, tdds::qos::plant_state_reader(mode, {}, kLoop));  // its own participant
  while (w.matched_participants().size() < 3) ASSERT_FALSE(wait.wait(10s).empty()) << "our readers never matched";
  EXPECT_EQ(w.matched(), 3);
  EXPECT_EQ(w.matched_in_deployment(), 2);
  const auto peers = w.matched_participants();
  EXPECT_EQ(std::count(peers.begin(), peers.end(), foreign->get()->guid().guidPrefix), 1);
  EXPECT_EQ(std::count(peers.begin(), peers.end(), ours->get()->guid().guidPrefix), 1);
}
