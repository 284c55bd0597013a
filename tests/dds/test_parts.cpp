// The parts of a Participant that hold no DDS entity, on made-up GUIDs: what discovery reported
// (PeerTable), admission on it (admission::Gate), writers reported once (IntrusionLog), and the
// secure mode's per-region LocalControl partitions (RegionPartitions). Real DDS runs of the same
// rules: test_dds.cpp (Entities.*).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <tsmpc/dds/admission.hpp>
#include <tsmpc/dds/admission_gate.hpp>
#include <tsmpc/dds/intrusions.hpp>
#include <tsmpc/dds/peer_table.hpp>
#include <tsmpc/dds/region_partitions.hpp>
#include <tsmpc/dds/topics.hpp>

namespace tdds = tsmpc::dds;
namespace adm = tsmpc::dds::admission;
using tdds::Guid;
using tdds::GuidPrefix;

namespace {

GuidPrefix prefix(uint8_t n) {
  GuidPrefix p;
  p.value[0] = 0x01;
  p.value[11] = n;
  return p;
}
Guid writer_of(uint8_t participant, uint8_t entity) {
  Guid g;
  g.guidPrefix = prefix(participant);
  g.entityId.value[3] = 0x02;
  g.entityId.value[2] = entity;
  return g;
}
std::vector<uint8_t> announce(const std::string& service, const std::string& deployment) {
  return adm::encode({service, deployment});
}

// A participant's parts as Participant wires them, with the intrusions its sink received.
struct Parts {
  explicit Parts(const std::string& deployment = "d1")
      : gate(peers, intrusions, adm::Announcement{"estimator", deployment}) {
    intrusions.set_sink([this](const tdds::Intrusion& i) { seen.push_back(i); });
    gate.set_own_prefix(prefix(100));
  }
  tdds::PeerTable peers;
  tdds::IntrusionLog intrusions;
  adm::Gate gate;
  std::vector<tdds::Intrusion> seen;
};

}  // namespace

TEST(DdsPeerTable, KeepsAnnouncementsLivenessAndPartitionsAndMovesTheEpoch) {
  tdds::PeerTable t;
  const uint64_t e0 = t.epoch();
  EXPECT_FALSE(t.peer(prefix(1)));
  t.participant_seen(prefix(1), "tsmpc-plant", announce("plant", "d1"));
  t.participant_seen(prefix(2), "rtps-tool", {'x', 'y'});  // no tsmpc announcement
  EXPECT_GT(t.epoch(), e0);
  ASSERT_TRUE(t.announced(prefix(1)));
  EXPECT_EQ(*t.announced(prefix(1)), (adm::Announcement{"plant", "d1"}));
  EXPECT_FALSE(t.announced(prefix(2)));
  EXPECT_TRUE(t.alive(prefix(2)));
  EXPECT_EQ(t.peer(prefix(2))->name, "rtps-tool");
  ASSERT_EQ(t.announced_peers().size(), 1u);  // the announced and alive only
  EXPECT_EQ(t.announced_peers()[0].first, prefix(1));
  const uint64_t e1 = t.epoch();
  t.participant_gone(prefix(1), "tsmpc-plant");
  EXPECT_GT(t.epoch(), e1);
  EXPECT_FALSE(t.alive(prefix(1)));
  EXPECT_EQ(t.peer(prefix(1))->name, "tsmpc-plant");  // kept for the names in reports
  EXPECT_TRUE(t.announced_peers().empty());
  // Writers' partitions: unknown until reported, then exactly those reported, gone when removed.
  const Guid w = writer_of(3, 7);
  EXPECT_FALSE(t.writes_in(w, "region-2"));
  t.writer_seen(w, {"region-2"});
  EXPECT_EQ(t.writes_in(w, "region-2"), std::optional<bool>(true));
  EXPECT_EQ(t.writes_in(w, "region-1"), std::optional<bool>(false));
  const uint64_t e2 = t.epoch();
  t.writer_gone(w);
  EXPECT_FALSE(t.writes_in(w, "region-2"));
  EXPECT_EQ(t.epoch(), e2);  // writers do not change participants' verdicts
}

TEST(DdsAdmissionGate, AdmitsTheExpectedServiceOfItsDeploymentAndBindsToOneParticipant) {
  Parts p;
  p.peers.participant_seen(prefix(1), "tsmpc-plant", announce("plant", "d1"));
  p.peers.participant_seen(prefix(2), "tsmpc-plant", announce("plant", "d1"));  // a second plant
  p.peers.participant_seen(prefix(3), "tsmpc-plant", announce("plant", "other"));
  p.peers.participant_seen(prefix(4), "stranger", announce("stranger", "d1"));
  const std::string topic = tdds::topic::plant_state;
  std::optional<GuidPrefix> bound;
  EXPECT_EQ(p.gate.admit(topic, writer_of(1, 1), 0, bound), adm::Verdict::admitted);
  EXPECT_EQ(p.gate.admit(topic, writer_of(3, 1), 0, bound), adm::Verdict::other_deployment);
  EXPECT_EQ(p.gate.admit(topic, writer_of(4, 1), 0, bound), adm::Verdict::wrong_service);
  EXPECT_EQ(p.gate.admit(topic, writer_of(5, 1), 0, bound), adm::Verdict::not_announced);  // never discovered
  bound = prefix(1);
  EXPECT_EQ(p.gate.admit(topic, writer_of(2, 1), 0, bound), adm::Verdict::not_bound);
  EXPECT_EQ(bound, prefix(1));
  // The bound participant left: the next admitted one succeeds it.
  p.peers.participant_gone(prefix(1), "tsmpc-plant");
  EXPECT_EQ(p.gate.admit(topic, writer_of(2, 1), 0, bound), adm::Verdict::admitted);
  EXPECT_EQ(bound, prefix(2));
  // Its own writers: always.
  EXPECT_EQ(p.gate.admit(topic, writer_of(100, 1), 0, bound), adm::Verdict::admitted);
  // Not a loop topic: anyone (such readers are never bound).
  std::optional<GuidPrefix> none;
  EXPECT_EQ(p.gate.admit(tdds::topic::run_event, writer_of(5, 1), 0, none), adm::Verdict::admitted);
  // LocalControl: a worker of the sample's region only.
  p.peers.participant_seen(prefix(6), "tsmpc-mpc-worker-2", announce("mpc-worker-2", "d1"));
  EXPECT_EQ(p.gate.admit(tdds::topic::local_control, writer_of(6, 1), 2, none), adm::Verdict::admitted);
  EXPECT_EQ(p.gate.admit(tdds::topic::local_control, writer_of(6, 2), 3, none), adm::Verdict::wrong_region);
}

TEST(DdsAdmissionGate, ReportsEachWriterNotAdmittedOnceAtDiscoveryOrFirstSample) {
  Parts p;
  p.peers.participant_seen(prefix(4), "stranger", announce("stranger", "d1"));
  p.peers.participant_seen(prefix(1), "tsmpc-plant", announce("plant", "d1"));
  const std::string topic = tdds::topic::plant_state;
  // A topic nobody reads here: discovery reports nothing.
  p.gate.writer_discovered(topic, writer_of(4, 1));
  EXPECT_TRUE(p.seen.empty());
  p.gate.watch(topic);
  p.gate.writer_discovered(topic, writer_of(4, 1));
  p.gate.writer_discovered(topic, writer_of(1, 1));  // the plant: admitted, no report
  ASSERT_EQ(p.seen.size(), 1u);
  EXPECT_EQ(p.seen[0].verdict, adm::Verdict::wrong_service);
  EXPECT_EQ(p.seen[0].participant, "stranger");
  EXPECT_EQ(p.seen[0].announced, "service=stranger deployment=d1");
  EXPECT_EQ(p.seen[0].topic, topic);
  EXPECT_NE(p.seen[0].text().find("its participant's service does not write this topic"), std::string::npos)
      << p.seen[0].text();
  // Its samples: refused, not reported again.
  std::optional<GuidPrefix> bound;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(p.gate.admit(topic, writer_of(4, 1), 0, bound), adm::Verdict::wrong_service);
  EXPECT_EQ(p.seen.size(), 1u);
  // An unknown participant's writer, reported at its first sample, announced "none".
  EXPECT_EQ(p.gate.admit(topic, writer_of(9, 1), 0, bound), adm::Verdict::not_announced);
  ASSERT_EQ(p.seen.size(), 2u);
  EXPECT_EQ(p.seen[1].announced, "none");
  EXPECT_EQ(p.seen[1].participant, "");
  // No sink: reports are dropped, and a later sink never gets them again.
  p.intrusions.set_sink(nullptr);
  EXPECT_EQ(p.gate.admit(topic, writer_of(9, 2), 0, bound), adm::Verdict::not_announced);
  EXPECT_TRUE(p.intrusions.reported(writer_of(9, 2)));
  EXPECT_EQ(p.seen.size(), 2u);
}

TEST(DdsAdmissionGate, CountsOnlyItsDeploymentsNonObserverPeersAndItself) {
  Parts p;
  p.peers.participant_seen(prefix(1), "tsmpc-recorder", announce("recorder", "d1"));
  p.peers.participant_seen(prefix(2), "tsmpc-bridge", announce("bridge", "d1"));        // an observer
  p.peers.participant_seen(prefix(3), "tsmpc-estimator", announce("estimator", "d2"));  // another deployment
  p.peers.participant_seen(prefix(4), "foreign", {});
  EXPECT_EQ(p.gate.in_deployment({prefix(1), prefix(2), prefix(3), prefix(4), prefix(5)}), 1);
  EXPECT_EQ(p.gate.in_deployment({prefix(100), prefix(1), prefix(1)}), 3);  // itself, and one entry per reader
  EXPECT_TRUE(p.gate.announced_as(prefix(1), "recorder"));
  EXPECT_FALSE(p.gate.announced_as(prefix(3), "estimator"));  // d2
  EXPECT_TRUE(p.gate.announced_as(prefix(100), "estimator"));  // itself
  EXPECT_EQ(p.gate.announced_by(prefix(100))->service, "estimator");
  EXPECT_FALSE(p.gate.announced_by(prefix(4)));
}

TEST(DdsRegionPartitions, AWorkerSpeaksOnlyForTheRegionOfItsPartition) {
  tdds::PeerTable peers;
  tdds::RegionPartitions parts(peers);
  const Guid w1 = writer_of(1, 1);
  EXPECT_TRUE(parts.allowed(w1, 2));  // partitions not reported yet: left to admission
  EXPECT_EQ(parts.unknown(), 1u);
  peers.writer_seen(w1, {"region-1"});
  EXPECT_TRUE(parts.allowed(w1, 1));
  EXPECT_FALSE(parts.allowed(w1, 2));
  EXPECT_FALSE(parts.allowed(w1, 7));
  EXPECT_EQ(parts.refusals(), 2u);
  EXPECT_EQ(parts.unknown(), 1u);
}
