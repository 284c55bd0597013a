#include <tsmpc/dds/qos.hpp>

#include <unistd.h>

#include <cstdint>
#include <cstdlib>

#include <algorithm>
#include <atomic>
#include <map>
#include <stdexcept>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/rtps/transport/SocketTransportDescriptor.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <tsmpc/dds/admission.hpp>
#include <tsmpc/dds/security.hpp>

#include "deploy/deployment.hpp"

namespace tsmpc::dds {

Mode parse_mode(const std::string& s) {
  if (s == "lockstep") return Mode::lockstep;
  if (s == "realtime") return Mode::realtime;
  throw std::invalid_argument("unknown mode '" + s + "' (expected lockstep or realtime)");
}

const char* to_string(Mode m) { return m == Mode::lockstep ? "lockstep" : "realtime"; }

namespace qos {

void validate(const RealtimeLoop& loop) {
  if (loop.depth < 1) throw std::invalid_argument("loop history depth " + std::to_string(loop.depth) + " is not >= 1");
}
Reliability parse_reliability(const std::string& s) {
  if (s == "reliable") return Reliability::reliable;
  if (s == "best-effort") return Reliability::best_effort;
  throw std::invalid_argument("unknown reliability '" + s + "' (expected reliable or best-effort)");
}

int realtime_writer_depth(Period period, const RealtimeLoop& loop) {
  const int64_t window = period.count() > 0 ? (Period(kRepairWindow).count() + period.count() - 1) / period.count() : 0;
  return static_cast<int>(std::clamp<int64_t>(std::max<int64_t>(window, loop.depth), 1, 65536));
}

namespace {

// Lockstep: every sample of the loop is needed (the run must be deterministic and the recording
// complete), so RELIABLE + KEEP_ALL: the writer only drops a sample once every reader acked it.
// VOLATILE: with TRANSIENT_LOCAL, Fast DDS 2.9 keeps acked samples in a KEEP_ALL history and the
// writer blocks once max_samples_per_instance is reached (measured: the loop stopped at step 512).
// No sample is lost at start-up: every loop writer is matched before the plant writes state 0
// (the READY protocol), and a reliable writer keeps each sample until its matched readers ack it.
constexpr int kLockstepMaxSamples = 2048;
constexpr int kMaxInstances = 256;  // LocalControl key is an octet
// Realtime: only the latest value is useful; KEEP_LAST so a stalled reader never blocks a writer.
// Readers: RealtimeLoop's reliability and depth (default 32: at a 1 ms period a process
// descheduled for a few ms (2 cores, 8 processes) lost states with depth 4, and a blender that
// never saw state k could not close step k). Writers: RELIABLE, and they hold kRepairWindow of
// samples so that a reliable reader (the recorder's) is repaired on a lossy link.
constexpr int kRecorderMaxSamples = 100000;

template <class Q>
void loop_common(Q& q, Mode mode, int realtime_depth) {
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  if (mode == Mode::lockstep) {
    q.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    q.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
    // Fast DDS requires max_samples >= max_instances * max_samples_per_instance.
    // LocalControl is keyed by an octet: room for all 256 so that samples of an out-of-range
    // region (refused by the services) can never use up an instance a real region needs.
    q.resource_limits().max_instances = kMaxInstances;
    q.resource_limits().max_samples_per_instance = kLockstepMaxSamples;
    q.resource_limits().max_samples = kMaxInstances * kLockstepMaxSamples;
    q.resource_limits().allocated_samples = 16;
  } else {
    q.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    q.history().depth = realtime_depth;
    q.resource_limits().max_instances = kMaxInstances;
    q.resource_limits().max_samples_per_instance = realtime_depth;
    q.resource_limits().max_samples = kMaxInstances * realtime_depth;
  }
}

template <class Q>
void deadline(Q& q, Mode mode, Period period) {
  // Lockstep: the run goes as fast as the machine allows; no deadline (infinite, the default).
  if (mode == Mode::realtime && period.count() > 0) q.deadline().period = to_duration(period);
}

}  // namespace

// Periodic heartbeats are time-driven load: each one reaches every matched reader, which arms a
// response timer (an event-thread wake-up) and answers with an ACKNACK, about three wake-ups per
// writer-reader pair and heartbeat, ~25 pairs here, whatever the rate (docs/performance.md:
// 100 ms instead of 20 ms cuts ~15 % of the context switches of a 250 Hz run).
// Lockstep: a KEEP_ALL writer frees a sample only once acked, and readers ack on heartbeats (the
// Fast DDS default of 3 s filled the 2048-sample history at 2,000 steps/s before the first ack);
// 100 ms holds at most ~200 samples at that rate, and end-of-run wait_acked() waits < 100 ms.

// Realtime: KEEP_LAST frees without acks; heartbeats only let a reader ask for a lost sample:
// half the loop readers' history, so a reliable loop reader asks for a loss while it is still of
// use, within [20 ms, 100 ms] (the writer holds it for kRepairWindow, the recorder's repair).
Period heartbeat_period(Mode mode, Period period, const RealtimeLoop& loop) {
  using std::chrono::milliseconds;
  if (mode == Mode::lockstep || period.count() <= 0) return milliseconds(100);
  return std::clamp<Period>(period * loop.depth / 2, milliseconds(20), milliseconds(100));
}

namespace {

fdds::DataWriterQos writer_base(Mode mode, Period period, const RealtimeLoop& loop) {
  validate(loop);
  fdds::DataWriterQos q = fdds::DATAWRITER_QOS_DEFAULT;
  loop_common(q, mode, realtime_writer_depth(period, loop));
  // Data-sharing off: explicit SHM/UDP transports only (see docs/topics.md, Fast DDS 2.9 notes).
  q.data_sharing().off();
  q.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(1, 0);
  q.reliable_writer_qos().times.heartbeatPeriod = to_duration(heartbeat_period(mode, period, loop));
  // Fast DDS 2.9 re-arms a nack-suppression timer per remote reader on every write, and a
  // timer re-armed while idle wakes the participant's event thread; with the default 0 s the
  // timer fires at once, so every write cost one such wake-up per reader. 5 ms: one per 5 ms
  // (measured, docs/performance.md). Only NACKs for samples sent < 5 ms ago are ignored; the
  // next heartbeat asks again (repairs here are rare: shared memory on one host).
  q.reliable_writer_qos().times.nackSupressionDuration = eprosima::fastrtps::Duration_t(0, 5000000);
  // No heartbeat piggybacked on data: Fast DDS 2.9 adds one to every write while a reader's
  // acks lag behind the oldest sample held (KEEP_LAST realtime under load), and every reader
  // answers each with an ACKNACK: under overload the repair traffic grew with the lag (1 ms
  // soak, one pair with and without: loop p50 45 vs 12 ms). The periodic heartbeat
  // (heartbeat_period) still lets a reader ask for a lost sample.
  q.reliable_writer_qos().disable_heartbeat_piggyback = true;
  // Synchronous publication: the sample leaves in write(), one thread less on the hot path.
  q.publish_mode().kind = fdds::SYNCHRONOUS_PUBLISH_MODE;
  return q;
}

fdds::DataReaderQos reader_base(Mode mode, const RealtimeLoop& loop) {
  validate(loop);
  fdds::DataReaderQos q = fdds::DATAREADER_QOS_DEFAULT;
  loop_common(q, mode, loop.depth);
  if (mode == Mode::realtime && loop.readers == Reliability::best_effort)
    q.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
  q.data_sharing().off();
  return q;
}

}  // namespace

eprosima::fastrtps::Duration_t to_duration(Period p) {
  const auto s = std::chrono::duration_cast<std::chrono::seconds>(p);
  const auto ns = (p - s).count();
  return eprosima::fastrtps::Duration_t(static_cast<int32_t>(s.count()), static_cast<uint32_t>(ns));
}

std::chrono::milliseconds participant_lease(Mode mode) {
  return mode == Mode::lockstep ? std::chrono::milliseconds(10000) : std::chrono::milliseconds(2000);
}

int participant_id(const std::string& participant_name, int regions) {
  // Unknown regions: the largest deployment's ids.
  return deploy::Deployment(regions > 0 ? regions : deploy::kMaxRegions)
      .participant_id(participant_name)
      .value_or(extra_participant_id(regions));
}

int extra_participant_id(int regions) {
  // Distinct within the process too: Fast DDS refuses a second participant with the same id.
  static std::atomic<int> next{0};
  // Above the deployment's ids (0..V+3) when V is known. Not from 68 up whatever V: measured, a
  // standby at id 102 and an observer at 94 never exchanged a sample (Swap.RealtimeFailover...),
  // where the same pair within 8..55 did.
  const int first = std::max(8, regions + 4);
  const int count = first <= 40 ? 56 - first : 120 - first;
  return first + static_cast<int>((::getpid() + next++) % count);
}

int max_participant_id(int domain) {
  constexpr int kPortBase = 7400, kDomainGain = 250, kUserUnicastOffset = 11, kParticipantGain = 2;
  const int fit = (65535 - kPortBase - kDomainGain * domain - kUserUnicastOffset) / kParticipantGain;
  return std::min(119, fit);
}

namespace {

// The default when no XML profile chose the transports: nothing leaves this host. Shared memory
// for user data; UDPv4 on loopback only (white-list 127.0.0.1) for discovery and for peers
// without shared memory; no multicast at all (a multicast socket is bound to the group address
// and would join it on every interface): discovery announces to the unicast ports of every
// participant id on 127.0.0.1 that services (0..V+3), standbys and tools (8..55, or above V + 3) use. A participant
// whose id is outside that range still finds the services: its own announcements reach them, and
// they answer it directly.
void local_transports(fdds::DomainParticipantQos& q) {
  namespace rtps = eprosima::fastdds::rtps;
  auto shm = std::make_shared<rtps::SharedMemTransportDescriptor>();
  shm->segment_size(2 * 1024 * 1024);  // as deploy/fastdds/shm.xml had (Fast DDS's default: 512 kB)
  auto udp = std::make_shared<rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.emplace_back(kLoopback);
  udp->maxInitialPeersRange = kLocalParticipantIds;
  q.transport().use_builtin_transports = false;
  q.transport().user_transports = {shm, udp};
  auto& b = q.wire_protocol().builtin;
  eprosima::fastrtps::rtps::Locator_t meta;
  meta.kind = LOCATOR_KIND_UDPv4;
  eprosima::fastrtps::rtps::IPLocator::setIPv4(meta, kLoopback);
  meta.port = 0;  // the participant id's metatraffic port (filled by Fast DDS)
  b.metatrafficUnicastLocatorList.clear();
  b.metatrafficUnicastLocatorList.push_back(meta);
  b.metatrafficMulticastLocatorList.clear();
  b.initialPeersList.clear();
  b.initialPeersList.push_back(meta);  // port 0: ids 0..maxInitialPeersRange-1
}

bool loopback(const std::string& address) {
  return address.rfind("127.", 0) == 0 || address == "::1" || address == "localhost" || address == "lo";
}

}  // namespace

std::optional<std::string> network_exposure(const fdds::DomainParticipantQos& q) {
  namespace rtps = eprosima::fastdds::rtps;
  // Fast DDS itself reads ROS_DISCOVERY_SERVER (it makes a simple-discovery participant a client).
  if (const char* ds = std::getenv("ROS_DISCOVERY_SERVER"); ds && *ds)
    return std::string("ROS_DISCOVERY_SERVER=") + ds + " (a Discovery Server over UDP)";
  if (q.transport().use_builtin_transports) return std::string("Fast DDS's builtin UDPv4 transport (every interface, multicast)");
  for (const auto& t : q.transport().user_transports) {
    if (std::dynamic_pointer_cast<rtps::SharedMemTransportDescriptor>(t)) continue;
    const auto sock = std::dynamic_pointer_cast<rtps::SocketTransportDescriptor>(t);
    if (!sock) return std::string("a transport of a kind tsmpc cannot check");
    if (sock->interfaceWhiteList.empty()) return std::string("a UDP/TCP transport without an interface white-list (every interface)");
    for (const auto& a : sock->interfaceWhiteList)
      if (!loopback(a)) return "a UDP/TCP transport white-listing " + a;
  }
  return std::nullopt;
}

fdds::DomainParticipantQos participant(const std::string& name, const ParticipantSettings& settings) {
  // Start from the factory's default, which is the default participant profile of the XML file
  // in FASTRTPS_DEFAULT_PROFILES_FILE when one is loaded (transports, discovery server: see
  // deploy/fastdds/); the timing that the control loop depends on is then always ours.
  // load_profiles() first: Fast DDS 2.9 loads the XML file only in create_participant(), after
  // this copy of the default would have been taken (idempotent).
  fdds::DomainParticipantFactory::get_instance()->load_profiles();
  fdds::DomainParticipantQos q = fdds::DomainParticipantFactory::get_instance()->get_default_participant_qos();
  q.name(name);
  // No XML profile chose the transports: the local default (closed to the network).
  if (q.transport().use_builtin_transports && q.transport().user_transports.empty() &&
      q.wire_protocol().builtin.discovery_config.discoveryProtocol == eprosima::fastrtps::rtps::DiscoveryProtocol_t::SIMPLE)
    local_transports(q);
  // Who this participant is, for the admission of its samples by the others (admission.hpp).
  const auto ud = admission::encode(admission::own(name, settings.trust.deployment));
  q.user_data().setValue(std::vector<eprosima::fastrtps::rtps::octet>(ud.begin(), ud.end()));
  auto& d = q.wire_protocol().builtin.discovery_config;
  d.leaseDuration = to_duration(settings.lease);
  d.leaseDuration_announcementperiod = to_duration(settings.announcement);
  // Our own ports (participant_id above) unless the XML profile fixed them.
  if (q.wire_protocol().participant_id < 0)
    q.wire_protocol().participant_id =
        settings.participant_id >= 0 ? settings.participant_id : participant_id(name, settings.regions);
  // DDS Security when a security directory is set (refuses the Discovery Server; security.hpp).
  if (const auto sec = security::settings_for(settings.trust.security_dir, settings.trust.security_identity, name))
    security::apply(q, *sec);
  return q;
}

// No DDS deadline on plant_state, membership and command: the services detect a missed period
// themselves (the plant's held command, the blender's degraded command, each counted and an
// event), and a reader deadline re-arms a timer on every sample (an event-thread wake-up per
// sample per reader, ~8 per step: docs/performance.md). local_control has one only with
// failover (Failover::on), where it is part of the ownership hand-off.
fdds::DataWriterQos plant_state_writer(Mode mode, Period period, const RealtimeLoop& loop) {
  return writer_base(mode, period, loop);
}
fdds::DataReaderQos plant_state_reader(Mode mode, Period, const RealtimeLoop& loop) { return reader_base(mode, loop); }
fdds::DataWriterQos membership_writer(Mode mode, Period period, const RealtimeLoop& loop) {
  return writer_base(mode, period, loop);
}
fdds::DataReaderQos membership_reader(Mode mode, Period, const RealtimeLoop& loop) { return reader_base(mode, loop); }

Period local_control_lease(Mode mode, Period period) {
  // Realtime: 1.5 periods. A standby must own the region within 3 periods of the owner's death:
  // the lease ends at most 1.5 periods after the owner's last write and the standby's next sample
  // follows within one more period, which leaves half a period for delivery and scheduling (with
  // a 2-period lease the bound is exactly 3 periods, which scheduling delay exceeds: 30.5 ms at
  // 10 ms was measured). Half a period of jitter on a live owner's write is still tolerated.
  if (mode == Mode::realtime && period.count() > 0) return 3 * period / 2;
  return std::chrono::seconds(2);  // lockstep: generous; a step may wait on the slowest process
}

fdds::DataWriterQos local_control_writer(Mode mode, Period period, const RealtimeLoop& loop, int strength,
                                         Failover failover) {
  auto q = writer_base(mode, period, loop);
  q.ownership().kind = fdds::EXCLUSIVE_OWNERSHIP_QOS;
  q.ownership_strength().value = static_cast<uint32_t>(strength);
  if (failover == Failover::off) return q;  // AUTOMATIC liveliness, infinite lease, no deadline
  // Deadline = the liveliness lease (2T), not T: Fast DDS 2.9 takes the instance from an owner
  // that misses its deadline, and with a deadline of T the period's jitter alone handed region
  // after region to a standby while the primary was alive (measured: 34 standby samples in 150
  // steps at 10 ms). A dead owner loses the instance after 2T either way.
  deadline(q, mode, period.count() > 0 ? local_control_lease(mode, period) : period);
  // MANUAL_BY_TOPIC: asserted by every write, so liveliness reflects the controller itself
  // (AUTOMATIC would be asserted by the middleware even with a hung worker thread).
  q.liveliness().kind = fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS;
  q.liveliness().lease_duration = to_duration(local_control_lease(mode, period));
  q.liveliness().announcement_period = to_duration(local_control_lease(mode, period) / 2);
  return q;
}
fdds::DataReaderQos local_control_reader(Mode mode, Period period, const RealtimeLoop& loop, Failover failover) {
  auto q = reader_base(mode, loop);
  q.ownership().kind = fdds::EXCLUSIVE_OWNERSHIP_QOS;
  if (failover == Failover::off) return q;
  // An idle writer's assert_liveliness travels in a heartbeat, which a best-effort reader
  // ignores (Fast DDS 2.9.1 StatelessReader::processHeartbeatMsg): the failover's readers stay
  // reliable, or a standby that is asserting would be reported lost.
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  deadline(q, mode, period.count() > 0 ? local_control_lease(mode, period) : period);  // see the writer
  q.liveliness().kind = fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS;
  q.liveliness().lease_duration = to_duration(local_control_lease(mode, period));
  return q;
}
fdds::DataWriterQos command_writer(Mode mode, Period period, const RealtimeLoop& loop) {
  return writer_base(mode, period, loop);
}
fdds::DataReaderQos command_reader(Mode mode, Period, const RealtimeLoop& loop) { return reader_base(mode, loop); }

// Data-sharing off on every endpoint, not only the loop ones: Fast DDS 2.9 enables it
// automatically for bounded types, and a late-joining TRANSIENT_LOCAL reader matched over
// data-sharing can miss the writer's sample (its history is cut to 3 samples; docs/operations.md,
// "Start-ups that never completed"). The SHM transport carries these samples instead.
fdds::DataWriterQos controller_config_writer() {
  fdds::DataWriterQos q = fdds::DATAWRITER_QOS_DEFAULT;
  q.data_sharing().off();
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = 1;  // per instance (region, controller_id): the current config
  return q;
}
namespace {
// Every controller's config (region, controller_id): Fast DDS's default of 10 instances held only
// 10 of a 16-region deployment's.
void every_controller(fdds::DataReaderQos& q) {
  q.resource_limits().max_instances = kMaxInstances;
  q.resource_limits().max_samples_per_instance = 1;
  q.resource_limits().max_samples = kMaxInstances;
}
}  // namespace
fdds::DataReaderQos controller_config_reader() {
  fdds::DataReaderQos q = fdds::DATAREADER_QOS_DEFAULT;
  q.data_sharing().off();
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = 1;
  every_controller(q);
  return q;
}
fdds::DataWriterQos run_event_writer() {
  fdds::DataWriterQos q = fdds::DATAWRITER_QOS_DEFAULT;
  q.data_sharing().off();
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(0, 100000000);
  q.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = 1000;  // events are rare except deadline misses; a late recorder gets the last 1000
  // A lost event is repaired within the 1 s a service waits for acks before it exits: with the
  // 3 s default a stop event lost on a lossy link is never repaired, and the recorder waits for it.
  q.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100000000);
  q.resource_limits().max_instances = 1;
  q.resource_limits().max_samples = 1000;
  q.resource_limits().max_samples_per_instance = 1000;
  q.resource_limits().allocated_samples = 16;
  return q;
}
fdds::DataReaderQos run_event_reader() {
  fdds::DataReaderQos q = fdds::DATAREADER_QOS_DEFAULT;
  q.data_sharing().off();
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = 1000;
  q.resource_limits().max_instances = 1;
  q.resource_limits().max_samples = 1000;
  q.resource_limits().max_samples_per_instance = 1000;
  q.resource_limits().allocated_samples = 16;
  return q;
}
fdds::DataWriterQos run_info_writer() { return controller_config_writer(); }
fdds::DataReaderQos run_info_reader() { return controller_config_reader(); }

fdds::DataReaderQos recorder_reader(fdds::DataReaderQos base) {
  base.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;  // whatever the loop's readers are
  base.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  base.resource_limits().max_instances = kMaxInstances;
  base.resource_limits().max_samples_per_instance = kRecorderMaxSamples;
  base.resource_limits().max_samples = kMaxInstances * kRecorderMaxSamples;
  base.resource_limits().allocated_samples = 64;
  return base;
}

fdds::DataReaderQos observer_reader(fdds::DataReaderQos base) {
  base.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
  base.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  base.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  base.history().depth = kObserverDepth;
  base.resource_limits().max_instances = kMaxInstances;
  base.resource_limits().max_samples_per_instance = kObserverDepth;
  base.resource_limits().max_samples = kMaxInstances * kObserverDepth;
  base.resource_limits().allocated_samples = 64;
  base.deadline().period = eprosima::fastrtps::c_TimeInfinite;
  return base;
}

namespace {
// The loop batches' writer and reader alike: VOLATILE, one instance, KEEP_LAST kLoopBatchDepth,
// every sample preallocated (at most 50 kB each).
template <class Q>
void loop_batch_common(Q& q) {
  q.data_sharing().off();
  q.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = kLoopBatchDepth;
  q.resource_limits().max_instances = 1;
  q.resource_limits().max_samples = kLoopBatchDepth;
  q.resource_limits().max_samples_per_instance = kLoopBatchDepth;
  q.resource_limits().allocated_samples = kLoopBatchDepth;
}
}  // namespace

fdds::DataWriterQos loop_batch_writer() {
  fdds::DataWriterQos q = fdds::DATAWRITER_QOS_DEFAULT;
  loop_batch_common(q);
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(0, 100000000);
  // For a reliable reader (a DDS tool): a lost batch is repaired within 100 ms.
  q.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100000000);
  // As the loop writers (writer_base): no heartbeat piggybacked on each batch (an ACKNACK back for
  // every one) and a 5 ms nack suppression (no timer wake-up per write).
  q.reliable_writer_qos().disable_heartbeat_piggyback = true;
  q.reliable_writer_qos().times.nackSupressionDuration = eprosima::fastrtps::Duration_t(0, 5000000);
  q.publish_mode().kind = fdds::SYNCHRONOUS_PUBLISH_MODE;
  return q;
}
fdds::DataReaderQos loop_batch_reader() {
  fdds::DataReaderQos q = fdds::DATAREADER_QOS_DEFAULT;
  loop_batch_common(q);
  q.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
  return q;
}

}  // namespace qos
}  // namespace tsmpc::dds
