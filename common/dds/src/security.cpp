#include <tsmpc/dds/security.hpp>

#include <cstdlib>
#include <filesystem>

#include <tsmpc/dds/topics.hpp>

namespace tsmpc::dds::security {
namespace fs = std::filesystem;
namespace fdds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

namespace {
std::string env(const char* name) {
  const char* v = std::getenv(name);
  return v ? std::string(v) : std::string();
}
std::string file_uri(const fs::path& p) { return "file://" + p.string(); }
}  // namespace

std::optional<Settings> from_env(const std::string& participant_name) {
  const std::string dir = env("TSMPC_SECURITY_DIR");
  if (dir.empty()) return std::nullopt;
  Settings s;
  s.dir = fs::absolute(dir).lexically_normal().string();
  s.identity = env("TSMPC_SECURITY_IDENTITY");
  if (s.identity.empty()) {
    s.identity = participant_name;
    if (s.identity.rfind("tsmpc-", 0) == 0) s.identity = s.identity.substr(6);
  }
  return s;
}

void apply(fdds::DomainParticipantQos& q, const Settings& s) {
  const auto proto = q.wire_protocol().builtin.discovery_config.discoveryProtocol;
  const bool ds_qos = proto == rtps::DiscoveryProtocol_t::CLIENT || proto == rtps::DiscoveryProtocol_t::SERVER ||
                      proto == rtps::DiscoveryProtocol_t::BACKUP || proto == rtps::DiscoveryProtocol_t::SUPER_CLIENT;
  const bool ds_env = !env("ROS_DISCOVERY_SERVER").empty();
  if (ds_qos || ds_env)
    throw SecurityError(
        "DDS Security (TSMPC_SECURITY_DIR=" + s.dir + ") cannot be combined with the Discovery Server in Fast DDS 2.9 " +
        (ds_qos ? "(the XML profile makes this participant a discovery CLIENT/SERVER)"
                : "(ROS_DISCOVERY_SERVER is set)") +
        "; secure discovery servers came with Fast DDS 2.10. Use the shm or udp profile (simple discovery) with "
        "security, or the Discovery Server without it.");

  const fs::path dir(s.dir), id = dir / s.identity;
  const fs::path files[] = {dir / "identity_ca.pem", dir / "permissions_ca.pem", dir / "governance.smime",
                            id / "cert.pem", id / "key.pem", id / "permissions.smime"};
  for (const auto& f : files) {
    std::error_code ec;
    if (!fs::is_regular_file(f, ec))
      throw SecurityError("DDS Security: " + f.string() + " not found (identity '" + s.identity +
                          "'; create the material with deploy/security/init.sh " + s.dir + ")");
  }
  auto& p = q.properties().properties();
  auto add = [&](const std::string& k, const std::string& v) { p.emplace_back(k, v); };
  add("dds.sec.auth.plugin", "builtin.PKI-DH");
  add("dds.sec.auth.builtin.PKI-DH.identity_ca", file_uri(files[0]));
  add("dds.sec.auth.builtin.PKI-DH.identity_certificate", file_uri(files[3]));
  add("dds.sec.auth.builtin.PKI-DH.private_key", file_uri(files[4]));
  add("dds.sec.access.plugin", "builtin.Access-Permissions");
  add("dds.sec.access.builtin.Access-Permissions.permissions_ca", file_uri(files[1]));
  add("dds.sec.access.builtin.Access-Permissions.governance", file_uri(files[2]));
  add("dds.sec.access.builtin.Access-Permissions.permissions", file_uri(files[5]));
  add("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

std::string region_partition(int region) { return "region-" + std::to_string(region); }

std::string local_control_partition(const std::string& identity) {
  const std::string prefix = "mpc-worker-";
  if (identity.rfind(prefix, 0) != 0 || identity.size() <= prefix.size()) return {};
  const char c = identity[prefix.size()];
  if (c < '1' || c > '0' + kRegions) return {};
  return region_partition(c - '0');
}

std::vector<std::string> local_control_reader_partitions() {
  std::vector<std::string> v;
  for (int r = 1; r <= kRegions; ++r) v.push_back(region_partition(r));
  return v;
}

std::string creation_failure(const Settings& s, int domain) {
  return "cannot create the secure participant of identity '" + s.identity + "' on domain " +
         std::to_string(domain) + ": DDS Security refused its material in " + s.dir +
         " (a tampered or unsigned permissions/governance file, a certificate not signed by identity_ca.pem, "
         "an expired grant or certificate, or a subject name that does not match; Fast DDS logs the check that "
         "failed above). Regenerate with deploy/security/init.sh, see docs/security.md.";
}

}  // namespace tsmpc::dds::security
