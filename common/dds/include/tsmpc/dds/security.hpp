#pragma once
// DDS Security of a participant (builtin PKI-DH, Access-Permissions, AES-GCM-GMAC), selected by
// qos::TrustSettings: the directory made by deploy/security/init.sh (--security-dir or
// TSMPC_SECURITY_DIR) and the identity to use (--security-identity or TSMPC_SECURITY_IDENTITY;
// default: the participant name without its "tsmpc-" prefix, i.e. the service name). See
// docs/security.md.
//
// Per-region restriction of LocalControl: DDS permissions cannot restrict a key, so in the secure
// mode an mpc-worker-N identity writes LocalControl in partition "region-N" (the only one its
// permissions allow), LocalControl readers subscribe to region-1..4, and Reader<LocalControl>
// drops (logs and counts) a sample whose region is not its writer's partition.
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>

namespace tsmpc::dds::security {

class SecurityError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Settings {
  std::string dir;       // absolute
  std::string identity;  // e.g. "plant", "mpc-worker-3"
};

// The settings of a participant called `participant_name` with the material in `dir` and
// `identity` ("" = the participant name without "tsmpc-"); nullopt when dir is empty (plain).
std::optional<Settings> settings_for(const std::string& dir, const std::string& identity,
                                     const std::string& participant_name);

// Adds the dds.sec.* properties to q. Throws SecurityError (clear message) when a file is missing
// or when q or ROS_DISCOVERY_SERVER selects the Discovery Server (Fast DDS 2.9 cannot secure it).
void apply(eprosima::fastdds::dds::DomainParticipantQos& q, const Settings& s);

// "region-N".
std::string region_partition(int region);
// The partition in which `identity` writes LocalControl: region-N for mpc-worker-N (any suffix
// after N and a '-', e.g. mpc-worker-12-standby, keeps N; N in 1..64), empty for other identities.
std::string local_control_partition(const std::string& identity);
// The partitions of a LocalControl reader of a deployment of `regions` regions: region-1..region-V.
std::vector<std::string> local_control_reader_partitions(int regions);

// The message for a secure participant that Fast DDS refused to create.
std::string creation_failure(const Settings& s, int domain);

// How often this process serialised two concurrent calls of Fast DDS 2.9.1's
// SecurityManager::match_builtin_endpoints / match_builtin_key_exchange_endpoints (each one would
// have corrupted a handshake or key-exchange match; security.cpp, docs/security.md).
std::uint64_t serialised_match_overlaps();
// True when libfastrtps's calls of those two functions reach the serialising definitions of
// security.cpp, i.e. this executable exports them (every executable linking tsmpc_dds does).
bool startup_race_workaround_active();

}  // namespace tsmpc::dds::security
