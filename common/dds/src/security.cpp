#include <tsmpc/dds/security.hpp>

#include <dlfcn.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>

#include <tsmpc/dds/topics.hpp>

#include "deploy/deployment.hpp"

namespace tsmpc::dds::security {
namespace fs = std::filesystem;
namespace fdds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

namespace {
std::string file_uri(const fs::path& p) { return "file://" + p.string(); }
}  // namespace

std::optional<Settings> settings_for(const std::string& dir, const std::string& identity,
                                     const std::string& participant_name) {
  if (dir.empty()) return std::nullopt;
  Settings s;
  s.dir = fs::absolute(dir).lexically_normal().string();
  s.identity = identity;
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
  // Fast DDS itself reads ROS_DISCOVERY_SERVER (it makes a simple-discovery participant a client).
  const char* ds = std::getenv("ROS_DISCOVERY_SERVER");
  const bool ds_env = ds && *ds;
  if (ds_qos || ds_env)
    throw SecurityError(
        "DDS Security (" + s.dir + ") cannot be combined with the Discovery Server in Fast DDS 2.9 " +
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
  static std::once_flag checked;  // see the workaround at the end of this file
  std::call_once(checked, [] {
    if (!startup_race_workaround_active())
      std::fprintf(stderr,
                   "tsmpc dds security: warning: this executable does not interpose Fast DDS 2.9.1's racy "
                   "SecurityManager matching (docs/security.md): secure start-ups may hang\n");
  });
}

std::string region_partition(int region) { return deploy::region_partition(region); }

std::string local_control_partition(const std::string& identity) {
  // The instance is the identity up to a suffix after its region ("mpc-worker-12-standby").
  const std::string prefix = std::string(deploy::loop_writer(topic::local_control)->name) + "-";
  if (identity.rfind(prefix, 0) != 0) return {};
  const auto end = identity.find('-', prefix.size());
  const auto i = deploy::parse_instance(identity.substr(0, end));
  if (!i || i->region < 1) return {};
  return region_partition(i->region);
}

std::vector<std::string> local_control_reader_partitions(int regions) {
  return deploy::Deployment(regions).region_partitions();
}

std::string creation_failure(const Settings& s, int domain) {
  return "cannot create the secure participant of identity '" + s.identity + "' on domain " +
         std::to_string(domain) + ": DDS Security refused its material in " + s.dir +
         " (a tampered or unsigned permissions/governance file, a certificate not signed by identity_ca.pem, "
         "an expired grant or certificate, or a subject name that does not match; Fast DDS logs the check that "
         "failed above). Regenerate with deploy/security/init.sh, see docs/security.md.";
}

// --- Workaround for a Fast DDS 2.9.1 start-up race (docs/security.md, "Fast DDS 2.9.1's secure start-up race, and the workaround") ---
//
// SecurityManager::match_builtin_endpoints() and match_builtin_key_exchange_endpoints() fill one
// shared temporary WriterProxyData/ReaderProxyData member each (temp_stateless_*, temp_volatile_*)
// without a lock, and are called concurrently: discovered_participant() runs on whichever receive
// thread delivered a new participant's DATA(p) (SHM and UDP, multicast and unicast: one thread each),
// participant_authorized() on the threads that deliver handshake messages. Two participants
// discovered at the same moment then overwrite each other's GUID/locators: the stateless (handshake)
// reader matches a wrong writer GUID and drops every handshake message of the real one, so that
// pair never authenticates and never sees each other's endpoints. Fixed upstream in 2.9.2 (#3373,
// "Replaced SecurityManager temporary ProxyDatas with ProxyPools"); Debian 12 ships 2.9.1.
//
// These two functions are exported and libfastrtps calls them through its PLT, so a definition
// here (linked into every tsmpc executable, which exports it because libfastrtps defines the same
// symbol) interposes and serialises them, one mutex per temporary; it then calls the library's own
// code (dlsym RTLD_NEXT). Lock order stays acyclic: the stateless-reader thread may hold that
// reader's mutex when it enters key-exchange matching, which takes only its own mutex and the
// volatile endpoints' ones; discovered_participant() holds no Fast DDS lock when it enters.
namespace {
using MatchFn = void (*)(void* security_manager, const void* participant_proxy_data);

struct Serialised {
  Serialised(const char* s, const char* w) : symbol(s), what(w) {}
  const char* symbol;
  const char* what;
  std::mutex mutex;
  std::atomic<std::uint64_t> overlaps{0};
  MatchFn original() {
    static_assert(sizeof(void*) == sizeof(MatchFn));
    void* f = ::dlsym(RTLD_NEXT, symbol);
    if (!f) {
      std::fprintf(stderr, "tsmpc dds security: %s not found in Fast DDS (%s): cannot serialise it\n", what,
                   ::dlerror());
      std::abort();
    }
    return reinterpret_cast<MatchFn>(f);
  }
  void call(MatchFn fn, void* self, const void* pdata) {
    std::unique_lock<std::mutex> lock(mutex, std::try_to_lock);
    if (!lock.owns_lock()) {  // the 2.9.1 race would have happened here
      const std::uint64_t n = ++overlaps;
      if (n <= 20 || n % 100 == 0)
        std::fprintf(stderr,
                     "tsmpc dds security: serialised concurrent Fast DDS %s (2.9.1 start-up race, "
                     "docs/security.md) [%llu]\n",
                     what, static_cast<unsigned long long>(n));
      lock.lock();
    }
    fn(self, pdata);
  }
};

Serialised g_stateless{"_ZN8eprosima8fastrtps4rtps8security15SecurityManager23match_builtin_endpointsERKNS1_"
                       "20ParticipantProxyDataE",
                       "SecurityManager::match_builtin_endpoints"};
Serialised g_volatile{"_ZN8eprosima8fastrtps4rtps8security15SecurityManager36match_builtin_key_exchange_"
                      "endpointsERKNS1_20ParticipantProxyDataE",
                      "SecurityManager::match_builtin_key_exchange_endpoints"};
}  // namespace

std::uint64_t serialised_match_overlaps() { return g_stateless.overlaps + g_volatile.overlaps; }

}  // namespace tsmpc::dds::security


// The interposers: same symbol names as the Fast DDS 2.9.1 members (this, const ParticipantProxyData&).
extern "C" {
void tsmpc_sec_match_builtin_endpoints(void* self, const void* pdata) __asm__(
    "_ZN8eprosima8fastrtps4rtps8security15SecurityManager23match_builtin_endpointsERKNS1_20ParticipantProxyDataE");
void tsmpc_sec_match_builtin_key_exchange_endpoints(void* self, const void* pdata) __asm__(
    "_ZN8eprosima8fastrtps4rtps8security15SecurityManager36match_builtin_key_exchange_endpointsERKNS1_"
    "20ParticipantProxyDataE");
}

__attribute__((visibility("default"), used)) void tsmpc_sec_match_builtin_endpoints(void* self, const void* pdata) {
  static const auto fn = tsmpc::dds::security::g_stateless.original();
  tsmpc::dds::security::g_stateless.call(fn, self, pdata);
}
__attribute__((visibility("default"), used)) void tsmpc_sec_match_builtin_key_exchange_endpoints(void* self,
                                                                                                 const void* pdata) {
  static const auto fn = tsmpc::dds::security::g_volatile.original();
  tsmpc::dds::security::g_volatile.call(fn, self, pdata);
}

namespace tsmpc::dds::security {
bool startup_race_workaround_active() {
  // What libfastrtps's PLT calls resolve to: ours only if this executable exports the symbols.
  return ::dlsym(RTLD_DEFAULT, g_stateless.symbol) == reinterpret_cast<void*>(&tsmpc_sec_match_builtin_endpoints) &&
         ::dlsym(RTLD_DEFAULT, g_volatile.symbol) ==
             reinterpret_cast<void*>(&tsmpc_sec_match_builtin_key_exchange_endpoints);
}
}  // namespace tsmpc::dds::security
