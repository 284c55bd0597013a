#pragma once
// The QoS of every topic, defined here and only here (see docs/topics.md for the reasons).
#include <chrono>
#include <optional>
#include <string>

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>

namespace tsmpc::dds {

enum class Mode { lockstep, realtime };
Mode parse_mode(const std::string& s);  // throws std::invalid_argument
const char* to_string(Mode m);

using Period = std::chrono::nanoseconds;

namespace qos {
namespace fdds = eprosima::fastdds::dds;

// Who a participant is and what it may be exposed to. The program's command line sets it
// (add_participant_options, service.hpp, maps the TSMPC_* environment to it in one place); the
// library reads no environment variable of its own.
struct TrustSettings {
  std::string deployment;         ///< token announced in USER_DATA; loop readers obey only writers of their own ("" = none)
  std::string security_dir;       ///< DDS Security material (deploy/security/init.sh DIR); "" = plain
  std::string security_identity;  ///< identity in security_dir; "" = the participant name without "tsmpc-"
  bool insecure_network = false;  ///< accept a transport profile that reaches other hosts without DDS Security
};

struct ParticipantSettings {
  std::chrono::milliseconds lease{2000};        ///< participant lease (participant_lease below)
  std::chrono::milliseconds announcement{400};  ///< SPDP announcement period
  int participant_id = -1;                      ///< ports; -1 = participant_id(name, regions)
  int regions = 0;                              ///< the deployment's regions (its model's vertices); 0 = unknown
  TrustSettings trust = {};                     ///< deployment, DDS Security, network exposure
};
// The services' participant lease. It is NOT what detects a dead or hung controller: that is
// the local-control writer liveliness (local_control_lease) and the deadlines. A remote
// participant whose lease expires is unmatched and re-discovered, and every VOLATILE sample
// written in between is lost to it; with 500 ms, processes starved of CPU on a busy 2-core
// machine are dropped and re-matched mid-run, which stalls lockstep runs (a lost state or
// local control) and leaves realtime readers without plant state. Lockstep: 10 s (a lost sample
// stops the run); realtime: 2 s (a crashed process's endpoints are gone after 2 s; Fast DDS's
// default is 20 s).
std::chrono::milliseconds participant_lease(Mode mode);
// The participant QoS: the XML default profile when FASTRTPS_DEFAULT_PROFILES_FILE names one
// (deploy/fastdds/; Fast DDS reads that variable itself), else the local transports (this host
// only: shared memory and UDP on loopback, no multicast); our timing, ids and USER_DATA
// announcement (admission.hpp, settings.trust.deployment); the security properties when
// settings.trust.security_dir is set.
fdds::DomainParticipantQos participant(const std::string& name, const ParticipantSettings& settings = {});
// What in q lets traffic leave this host, or nullopt when nothing does. Participant::create
// refuses an exposed participant unless it is secure or TrustSettings::insecure_network.
std::optional<std::string> network_exposure(const fdds::DomainParticipantQos& q);
inline constexpr const char* kLoopback = "127.0.0.1";
// Participant ids the local transports announce to: every id a domain has (the loop's 0..V+3 go up
// to 67 for 64 regions; extra_participant_id() below).
inline constexpr uint32_t kLocalParticipantIds = 120;

// The participant id, which fixes a participant's ports (7400 + 250 d + 10/11 + 2 id). Fast DDS's
// automatic id makes every process probe the ports from id 0 upwards, so services starting
// together open each other's shared-memory ports, and a port's health check (1 s) can declare a
// live but descheduled owner dead and take its port: that participant then receives nothing and
// matches nobody (on a busy 2-core machine: start-ups where one service never matches). Each
// service therefore has its own id, from the deployment of `regions` regions
// (deploy::Deployment::participant_id: plant 0, estimator 1, mpc-worker-N 1+N, blender V+2,
// recorder V+3, by participant name "tsmpc-<service>"; `regions` 0, unknown: those of 64 regions);
// any other participant, and a second worker of a region (standby, takeover), gets
// extra_participant_id().
int participant_id(const std::string& participant_name, int regions);
// first + (pid + n) mod (56 - first) for the process's n-th call, first = max(8, V + 4): above the
// deployment's own ids when the caller knows its `regions` V (a standby worker), 8..55 when not
// (0: tsmpcctl, the bridge, tools, which can meet a worker's id in a deployment of more than 6
// regions); for V above 36, V + 4..119. Distinct within a process (Fast DDS refuses a second
// participant with the same id), ports below 65536 up to domain 232 for V up to 36.
int extra_participant_id(int regions = 0);
// The largest participant id whose ports exist on `domain` under the RTPS default port mapping
// (user unicast port 7400 + 250 domain + 11 + 2 id <= 65535) and stay below the next domain's
// ports (id <= 119): 119 up to domain 231, 62 at domain 232.
int max_participant_id(int domain);

// The realtime loop topics' QoS (plant_state, membership, local_control, command): a parameter,
// without a default, of every loop-topic QoS function, so no endpoint is made without the
// program's choice. The services take it from the common options --loop-reliability and
// --loop-depth (CommonOptions::loop, ServiceContext::realtime_loop); tools, benches and tests
// that parse no common options pass RealtimeLoop{} (the options' defaults). Lockstep ignores it
// (always RELIABLE KEEP_ALL). The writers stay RELIABLE in every variant, so the recorder's
// readers (recorder_reader: RELIABLE) are repaired whatever the loop's readers are; a writer
// holds its samples for at least kRepairWindow (the recorder's repair). The network study
// compares the variants (docs/network.md).
enum class Reliability { reliable, best_effort };
struct RealtimeLoop {
  Reliability readers = Reliability::best_effort;  // the loop readers of the services
  int depth = 32;                                  // the loop readers' history (KEEP_LAST), >= 1; heartbeats follow it
};
// Throws std::invalid_argument on depth < 1 (the options refuse it first; the endpoint QoS
// functions check it too).
void validate(const RealtimeLoop& loop);
Reliability parse_reliability(const std::string& s);  // "reliable" | "best-effort"; throws std::invalid_argument
inline constexpr std::chrono::milliseconds kRepairWindow{1000};
// A realtime loop writer's history depth: the loop readers' depth, and at least kRepairWindow of
// periods (at most 65536).
int realtime_writer_depth(Period period, const RealtimeLoop& loop);
// The realtime writers' heartbeat period: half the loop readers' history, within [20 ms, 100 ms].
Period heartbeat_period(Mode mode, Period period, const RealtimeLoop& loop);

// Loop topics. period = the realtime wall-clock period (ignored in lockstep); loop = the realtime
// loop's setting (above), always right after the period.
fdds::DataWriterQos plant_state_writer(Mode mode, Period period, const RealtimeLoop& loop);
fdds::DataReaderQos plant_state_reader(Mode mode, Period period, const RealtimeLoop& loop);
fdds::DataWriterQos membership_writer(Mode mode, Period period, const RealtimeLoop& loop);
fdds::DataReaderQos membership_reader(Mode mode, Period period, const RealtimeLoop& loop);
// Failover to a hot standby, a property of the whole deployment (--failover on every service,
// compose: TSMPC_FAILOVER=1): on, a local-control writer's MANUAL_BY_TOPIC liveliness
// (local_control_lease) and, in realtime, its deadline release a dead or hung owner's region to
// the next strongest writer; off (the default), ownership is EXCLUSIVE all the same (a stronger
// writer takes a region from its next sample: live swap) but a dead owner keeps its region until
// its participant lease ends. The machinery costs an event-thread wake-up per write and per
// sample received, about half of all context switches of a step (docs/performance.md), so it is
// paid only by deployments that have a standby to fail over to. A reader with failover on does
// not match a writer without it (the liveliness it requests is not offered).
enum class Failover { off, on };
fdds::DataWriterQos local_control_writer(Mode mode, Period period, const RealtimeLoop& loop, int strength,
                                         Failover failover = Failover::off);
fdds::DataReaderQos local_control_reader(Mode mode, Period period, const RealtimeLoop& loop,
                                         Failover failover = Failover::off);
fdds::DataWriterQos command_writer(Mode mode, Period period, const RealtimeLoop& loop);
fdds::DataReaderQos command_reader(Mode mode, Period period, const RealtimeLoop& loop);

// Durable/system topics (same in both modes).
fdds::DataWriterQos controller_config_writer();
fdds::DataReaderQos controller_config_reader();
fdds::DataWriterQos run_event_writer();
fdds::DataReaderQos run_event_reader();
fdds::DataWriterQos run_info_writer();
fdds::DataReaderQos run_info_reader();

// The recorder reads everything and must lose nothing: KEEP_ALL on every reader.
fdds::DataReaderQos recorder_reader(fdds::DataReaderQos base);

// An observer's (the bridge's) reader of a loop or event topic: `base` made BEST_EFFORT, VOLATILE,
// KEEP_LAST kObserverDepth, so no writer ever waits for it (no acks to hold a KEEP_ALL lockstep
// writer's history, no wait_for_acknowledgments at exit) and a stalled observer only loses samples.
inline constexpr int kObserverDepth = 256;
fdds::DataReaderQos observer_reader(fdds::DataReaderQos base);

// The recorder's loop batches (LoopBatch, at most one per --batch-ms): the writer RELIABLE (so a
// reliable DDS tool matches it too), KEEP_LAST kLoopBatchDepth, VOLATILE, never blocking (KEEP_LAST:
// a stalled reader only loses batches, and nothing waits for acks); an observer's reader BEST_EFFORT
// with the same depth, for observer_reader's reasons and its cost (no heartbeats, no ACKNACKs). A
// batch that reaches a reader whose side of the match is not done yet is dropped there: the writer
// repeats its greeting until a batch with samples went out (LoopBatchWriter).
inline constexpr int kLoopBatchDepth = 16;
fdds::DataWriterQos loop_batch_writer();
fdds::DataReaderQos loop_batch_reader();

// MANUAL_BY_TOPIC liveliness lease of the local-control writers (with failover on).
Period local_control_lease(Mode mode, Period period);

eprosima::fastrtps::Duration_t to_duration(Period p);
}  // namespace qos
}  // namespace tsmpc::dds
