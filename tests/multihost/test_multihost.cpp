// Across hosts: three network namespaces (plant + estimator in A, the four workers in B, blender +
// recorder in C) joined by veth pairs through a bridge namespace, UDPv4 only with the interfaces
// white-listed to each namespace's own address. The default scenario in lockstep equals the
// one-host run to 1e-12 with simple (multicast) discovery and with the Discovery Server; a link cut
// for 2 s degrades a realtime run (deadline events) and the run recovers; in lockstep the run
// pauses and resumes without losing or duplicating a step (both print the recovery time). Needs
// root and `ip netns` (skipped otherwise). Impaired links (scripts/impair.sh, tsmpc-impair;
// skipped without them or iptables): the probe measures the delay and loss asked for, lockstep
// across an impaired link equals the one-host run, and the realtime loop survives delay, jitter
// and loss on the plant's host with every state and applied command recorded.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "analysis/analysis.hpp"
#include "netimpair/netimpair.hpp"

#include "process.hpp"
#include "recording/run_db.hpp"
#include "system_test.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using tsmpc::test::Process;
namespace rec = tsmpc::recording;

namespace {

using tsmpc::test::kBin;
using tsmpc::test::kSrc;
using tsmpc::test::kSystem;

int sh(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }
std::string out_of(const std::string& cmd) {
  std::string r;
  if (FILE* f = ::popen(cmd.c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, f)) r += buf;
    ::pclose(f);
  }
  return r;
}

std::string skip_reason() {
  if (::geteuid() != 0) return "test_multihost needs root (network namespaces)";
  const std::string probe = "tsmpc-mh-probe-" + std::to_string(::getpid());
  if (sh("ip netns add " + probe) != 0) return "`ip netns add` is not available here";
  sh("ip netns del " + probe);
  return {};
}

enum class Discovery { simple, server };

// A command's figures and the text they were read from: a figure it did not print fails the
// test with that text.
struct Figures {
  std::map<std::string, double> values;
  std::vector<std::string> stray;  // lines that are not "name value"
  std::string text;
  bool empty() const { return values.empty(); }
  double at(const std::string& name) const {
    const auto it = values.find(name);
    if (it == values.end()) throw std::runtime_error("no figure '" + name + "' in:\n" + text);
    return it->second;
  }
};

class Multihost : public tsmpc::test::SystemTest {
 protected:
  Multihost() : SystemTest({.dir_prefix = "tsmpc-mh"}) {}
  void SetUp() override {
    if (const std::string why = skip_reason(); !why.empty()) GTEST_SKIP() << why;
    SystemTest::SetUp();
    if (HasFatalFailure()) return;
    prefix_ = "tsmpc-mh-" + std::to_string(::getpid()) + "-" + std::to_string(++counter_);
    created_ = true;
    ASSERT_EQ(sh("ip netns add " + ns("br")), 0);
    ASSERT_EQ(sh("ip -n " + ns("br") + " link add br0 type bridge mcast_snooping 0"), 0);
    ASSERT_EQ(sh("ip -n " + ns("br") + " link set br0 up"), 0);
    for (int i = 0; i < 3; ++i) {
      const std::string h = host(i);
      ASSERT_EQ(sh("ip netns add " + ns(h)), 0);
      ASSERT_EQ(sh("ip -n " + ns("br") + " link add v" + h + " type veth peer name eth0 netns " + ns(h)), 0);
      ASSERT_EQ(sh("ip -n " + ns("br") + " link set v" + h + " master br0 up"), 0);
      ASSERT_EQ(sh("ip -n " + ns(h) + " addr add " + addr(i) + "/24 dev eth0"), 0);
      ASSERT_EQ(sh("ip -n " + ns(h) + " link set eth0 up"), 0);
      ASSERT_EQ(sh("ip -n " + ns(h) + " link set lo up"), 0);
      ASSERT_EQ(sh("ip -n " + ns(h) + " route add 224.0.0.0/4 dev eth0"), 0);  // RTPS multicast
    }
  }
  void after_processes() override {
    if (!created_) return;
    for (const int i : std::set<int>(impaired_)) lift(i);
    for (const char* h : {"a", "b", "c", "br"}) {
      const int rc = std::system(("ip netns del " + ns(h)).c_str());
      if (rc != 0) std::cerr << "teardown: ip netns del " << ns(h) << " failed (" << rc << ")\n";
    }
  }

  static std::string host(int i) { return std::string(1, static_cast<char>('a' + i)); }
  static std::string addr(int i) { return "10.77.1." + std::to_string(i + 1); }
  std::string ns(const std::string& h) const { return prefix_ + "-" + h; }

  // The Fast DDS profile of a namespace: UDPv4 only, white-listed to its address; as a client
  // of the Discovery Server at C's address when asked. Written once, complete, under its name
  // (rename): the processes of a host read it while the next ones are spawned, and a file
  // rewritten in place was once read truncated (workers started with Fast DDS's defaults).
  std::string profile(int i, Discovery d) {
    const std::string path = dir_ + "/fastdds-" + host(i) + (d == Discovery::server ? "-ds" : "") + ".xml";
    if (fs::exists(path)) return path;
    write_profile(path + ".tmp", i, d);
    fs::rename(path + ".tmp", path);
    return path;
  }
  void write_profile(const std::string& path, int i, Discovery d) {
    std::ofstream f(path);
    f << "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<dds><profiles "
         "xmlns=\"http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles\">\n"
         "<transport_descriptors><transport_descriptor><transport_id>mh_udp</transport_id><type>UDPv4</type>"
         "<interfaceWhiteList><address>"
      << addr(i)
      << "</address>" << (d == Discovery::server ? "<address>127.0.0.1</address>" : "")
      << "</interfaceWhiteList></transport_descriptor></transport_descriptors>\n"
         "<participant profile_name=\"mh\" is_default_profile=\"true\"><rtps>"
         "<userTransports><transport_id>mh_udp</transport_id></userTransports>"
         "<useBuiltinTransports>false</useBuiltinTransports>";
    if (d == Discovery::server)
      f << "<builtin><discovery_config><discoveryProtocol>CLIENT</discoveryProtocol><discoveryServersList>"
           "<RemoteServer prefix=\"44.53.00.5f.45.50.52.4f.53.49.4d.41\"><metatrafficUnicastLocatorList><locator>"
           "<udpv4><address>"
        << addr(2)
        << "</address><port>11811</port></udpv4></locator></metatrafficUnicastLocatorList></RemoteServer>"
           "</discoveryServersList></discovery_config></builtin>";
    f << "</rtps></participant>\n</profiles></dds>\n";
  }

  // `argv` in the namespace of host `host_index`, with that host's profile.
  Process& spawn_on(int host_index, Discovery d, const std::string& name, const std::vector<std::string>& argv) {
    // The hosts' profiles reach beyond loopback: the services run them only when told so.
    std::vector<std::string> a = {"/usr/sbin/ip", "netns", "exec", ns(host(host_index)), "/usr/bin/env",
                                  "FASTRTPS_DEFAULT_PROFILES_FILE=" + profile(host_index, d),
                                  "TSMPC_INSECURE_NETWORK=1"};
    a.insert(a.end(), argv.begin(), argv.end());
    return spawn(name, a);
  }
  // plant + estimator in A (0), workers in B (1), blender + recorder in C (2).
  void start_system(Discovery d, const std::vector<std::string>& common, const std::vector<std::string>& plant_extra) {
    if (d == Discovery::server) {
      // The server too is UDP-only and white-listed (its default shared-memory locators are
      // unreachable for clients without the SHM transport).
      spawn("discovery-server", {"/usr/sbin/ip", "netns", "exec", ns("c"), "/usr/bin/env",
                                 "FASTRTPS_DEFAULT_PROFILES_FILE=" + profile(2, Discovery::simple),
                                 "/usr/bin/fast-discovery-server", "-i", "0", "-l", addr(2), "-p", "11811"});
    }
    std::vector<std::string> plant_args = {"--run-id", "mh"};
    plant_args.insert(plant_args.end(), plant_extra.begin(), plant_extra.end());
    for (const auto& s : tsmpc::test::deployment(system_, db(), plant_args)) {
      const int h = s.region ? 1 : (s.name == "plant" || s.name == "estimator") ? 0 : 2;
      std::vector<std::string> extra = common;
      if (const auto own = service_args_.find(s.name); own != service_args_.end())
        extra.insert(extra.end(), own->second.begin(), own->second.end());
      extra.insert(extra.end(), {"--domain", std::to_string(domain_), "--startup-timeout", "40"});
      spawn_on(h, d, s.name, tsmpc::test::command_of(s, extra));
    }
  }
  std::string db() const { return dir_ + "/runs.db"; }
  uint64_t tx_bytes(int i) {
    return std::strtoull(out_of("ip netns exec " + ns(host(i)) + " cat /sys/class/net/eth0/statistics/tx_bytes").c_str(),
                         nullptr, 10);
  }
  void link(int i, bool up) {
    ASSERT_EQ(sh("ip -n " + ns("br") + " link set v" + host(i) + (up ? " up" : " down")), 0);
  }
  // Recorded plant states so far (the recorder commits in batches; 0 before the run exists).
  std::size_t recorded_states() {
    try {
      rec::RunReader r(db());
      return r.plant_state("mh").size();
    } catch (const std::exception&) {
      return 0;
    }
  }
  bool wait_recorded(std::size_t n, std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (recorded_states() >= n) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

  // Impairment of host i's eth0 (both directions) by scripts/impair.sh; "" when the tools for it
  // are missing.
  static std::string impair_skip_reason() {
    if (!fs::exists(kBin + "/tsmpc-impair")) return "tsmpc-impair not built (libnetfilter-queue-dev missing)";
    if (sh("command -v iptables") != 0) return "iptables (iptables-nft) is not installed";
    return {};
  }
  std::string impair_cmd(const std::string& verb, int i) const {
    return "TSMPC_IMPAIR=" + kBin + "/tsmpc-impair " + kSrc + "/scripts/impair.sh " + verb + " --netns " + ns(host(i));
  }
  // Applies `args` on host i; the script's exit status (its output goes to the test's directory).
  int impair(int i, const std::string& args) {
    impaired_.insert(i);
    const std::string log = dir_ + "/impair-" + host(i) + ".log";
    const int rc = std::system((impair_cmd("apply", i) + " " + args + " >" + log + " 2>&1").c_str());
    if (rc != 0) std::cerr << "impair.sh apply failed:\n" << tsmpc::test::read_file(log);
    return rc;
  }
  // Lifts it; what tsmpc-impair did.
  Figures lift(int i) {
    impaired_.erase(i);
    return figures_of(impair_cmd("lift", i), "lift-" + host(i));
  }
  // The "name value" lines `cmd` prints on stdout, line by line: any other line fails the test.
  // Its stderr is kept apart (in the test's directory), not parsed, and shown in those failures.
  Figures figures_of(const std::string& cmd, const std::string& name) {
    const std::string err = dir_ + "/" + name + ".stderr";
    Figures f;
    f.text = out_of(cmd + " 2>" + err);
    std::istringstream in(f.text);
    for (std::string line; std::getline(in, line);) {
      std::istringstream l(line);
      std::string k;
      double v = 0;
      if (l >> k >> v && (l >> std::ws).eof())
        f.values[k] = v;
      else
        f.stray.push_back(line);
    }
    f.text = "---- " + cmd + " (stdout) ----\n" + f.text + "---- (stderr) ----\n" + tsmpc::test::read_file(err);
    EXPECT_TRUE(f.stray.empty()) << "lines that are not \"name value\":\n" << f.text;
    return f;
  }
  // tsmpc-impair probe from host `from` to host `to`: one-way delay and loss of `n` datagrams.
  Figures probe(int from, int to, int n) {
    return figures_of(kBin + "/tsmpc-impair probe --from-netns " + ns(host(from)) + " --to-netns " + ns(host(to)) +
                          " --to " + addr(to) + " --count " + std::to_string(n) + " --interval-ms 1",
                      "probe-" + host(from) + host(to));
  }

  // Every loop sample a service wrote is in the recording: the rows of each topic against the
  // writers' own counts (their "stopping:" lines: what the loop's best-effort readers never got
  // was never answered, so it was never written). Waits for the writers' exits.
  void expect_every_written_sample_recorded(std::size_t steps) {
    const auto count = [&](const std::string& service, const std::string& what) {
      expect_clean_exit(service, 60s);
      const std::string log = tsmpc::test::read_file(proc(service).log_file());
      const auto at = log.find("stopping: ");
      EXPECT_NE(at, std::string::npos) << service << " said nothing of what it wrote:\n" << log;
      const auto of = log.find(" " + what, at);
      return at == std::string::npos || of == std::string::npos
                 ? std::size_t{0}
                 : static_cast<std::size_t>(std::strtoul(log.c_str() + at + 10, nullptr, 10));
    };
    const std::size_t memberships = count("estimator", "memberships published");
    std::size_t locals = 0;
    for (int i = 1; i <= 4; ++i) locals += count("mpc-worker-" + std::to_string(i), "local controls published");
    const std::size_t commands = count("blender", "commands (");
    rec::RunReader r(db());
    std::cout << "written: " << steps << " states, " << memberships << " memberships, " << locals
              << " local controls, " << commands << " commands; recorded: " << r.plant_state("mh").size() << ", "
              << r.membership("mh").size() << ", " << r.local_control("mh").size() << ", " << r.commands("mh").size()
              << "\n";
    EXPECT_EQ(r.plant_state("mh").size(), steps);
    EXPECT_EQ(r.membership("mh").size(), memberships);
    EXPECT_EQ(r.local_control("mh").size(), locals);
    EXPECT_EQ(r.commands("mh").size(), commands);
  }

  static inline int counter_ = 0;
  std::map<std::string, std::vector<std::string>> service_args_;  // a service's own extra arguments
  std::set<int> impaired_;
  bool created_ = false;
  std::string prefix_;
  std::string system_ = kSystem;  // the system file every service gets
};

// The one-host lockstep run of the default scenario (shared memory, root namespace): the baseline
// the namespace runs are compared with, not the subject of these tests. Computed once, with no
// second chance: a failed start-up fails the tests that compare with it, and the services' logs
// are printed.
std::vector<rec::PlantStateRow> one_host_run() {
  char tmpl[] = "/tmp/tsmpc-mh-ref-XXXXXX";
  if (!::mkdtemp(tmpl)) return std::vector<rec::PlantStateRow>{};
  const std::string d = tmpl,
                    dom = std::to_string(tsmpc::test::domain_for("Multihost.one_host_reference"));
  std::vector<std::unique_ptr<Process>> ps;
  for (const auto& s : tsmpc::test::deployment(kSystem, d + "/runs.db", {"--run-id", "ref"})) {
    ps.push_back(std::make_unique<Process>(
        s.name, tsmpc::test::command_of(s, {"--domain", dom, "--startup-timeout", "40"}), d + "/" + s.name + ".log"));
  }
  Process* recorder = ps.front().get();  // started first
  Process* plant = ps.back().get();      // started last
  plant->wait(60s);
  recorder->wait(30s);
  std::vector<rec::PlantStateRow> st;
  try {
    st = rec::RunReader(d + "/runs.db").plant_state("ref");
  } catch (const std::exception&) {
  }
  if (st.size() != 100u) {
    std::cerr << "one-host reference run failed: " << st.size() << " states recorded\n";
    for (const auto& p : ps) std::cerr << "---- " << p->name() << " ----\n" << tsmpc::test::read_file(p->log_file());
  }
  ps.clear();
  tsmpc::test::clean_shm(std::stoi(dom));  // its processes are gone: the domain's port files too
  std::error_code ec;
  fs::remove_all(d, ec);
  return st;
}
const std::vector<rec::PlantStateRow>& one_host_reference() {
  static const std::vector<rec::PlantStateRow> ref = one_host_run();
  return ref;
}

void expect_equal_to_reference(const std::string& db) {
  const auto& ref = one_host_reference();
  ASSERT_EQ(ref.size(), 100u) << "one-host reference run failed";
  rec::RunReader r(db);
  auto info = r.find_run("mh");
  ASSERT_TRUE(info);
  EXPECT_TRUE(info->complete);
  const auto st = r.plant_state("mh");
  ASSERT_EQ(st.size(), ref.size());
  for (std::size_t k = 0; k < st.size(); ++k) {
    ASSERT_EQ(st[k].step, ref[k].step);
    for (std::size_t i = 0; i < 6; ++i) ASSERT_NEAR(st[k].x[i], ref[k].x[i], 1e-12) << "x" << i << " step " << k;
    for (std::size_t i = 0; i < 3; ++i) ASSERT_NEAR(st[k].u_prev[i], ref[k].u_prev[i], 1e-12) << "u" << i << " step " << k;
  }
  EXPECT_EQ(r.commands("mh").size(), 100u);
  EXPECT_EQ(r.local_control("mh").size(), 400u);
}

}  // namespace

TEST_F(Multihost, LockstepUdpAcrossNamespacesEqualsOneHost) {
  start_system(Discovery::simple, {}, {});
  expect_clean_exit("plant", 60s);
  expect_clean_exit("recorder", 30s);
  expect_equal_to_reference(db());
  // Every namespace really sent its traffic over its veth (its own address, white-listed).
  for (int i = 0; i < 3; ++i) EXPECT_GT(tx_bytes(i), 50000u) << "namespace " << host(i);
  // Exposed without DDS Security, by explicit choice (TSMPC_INSECURE_NETWORK=1): every service
  // says so in the run, once.
  std::map<std::string, int> insecure;
  for (const auto& e : rec::RunReader(db()).events("mh"))
    if (e.kind == "insecure_network") ++insecure[e.source];
  for (const char* s : {"plant", "estimator", "mpc-worker-1", "mpc-worker-2", "mpc-worker-3", "mpc-worker-4", "blender",
                        "recorder"})
    EXPECT_EQ(insecure[s], 1) << s;
}

// Every participant a CLIENT of fast-discovery-server in namespace C: no multicast at all. The
// client profiles white-list loopback too: Fast DDS sends to a peer whose locator is one of this
// host's own addresses over 127.0.0.1, so without it the participants of C (blender, recorder,
// and the server) would reach nobody in their own namespace. Loopback is per namespace: traffic
// between namespaces still crosses the veths.
TEST_F(Multihost, LockstepDiscoveryServerAcrossNamespacesEqualsOneHost) {
  // fast-discovery-server (2.9) serves domain 0 and ignores other domains' participants; these
  // namespaces are private networks (UDP only, no shared memory), so domain 0 is safe here.
  domain_ = 0;
  start_system(Discovery::server, {}, {});
  expect_clean_exit("plant", 60s);
  expect_clean_exit("recorder", 30s);
  expect_equal_to_reference(db());
  for (int i = 0; i < 3; ++i) EXPECT_GT(tx_bytes(i), 50000u) << "namespace " << host(i);
}

// The wall clock in ns since the Unix epoch, the clock of the samples' source timestamps (the
// namespaces share this host's clock).
std::int64_t epoch_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// The workers' link cut for 2 s mid-run (the stimulus is the cut's length, not a wait for an
// event). Recovery time: from the link coming back to the first command after it that blends all
// four regions and was applied at its own step (no deadline_miss of the plant there), by its
// source time (the blender's write).
TEST_F(Multihost, RealtimeCutLinkDegradesAndRecovers) {
  // 50 ms periods; the workers' link is cut for 2 s (40 periods) once 20 states are recorded.
  system_ = tsmpc::test::system_with_ts(kSystem, "0.05", dir_);
  start_system(Discovery::simple, {"--mode", "realtime", "--period", "0.05", "--participant-lease-ms", "2000"},
               {"--steps", "160"});
  ASSERT_TRUE(wait_recorded(20, 40s)) << "the run did not start";
  link(1, false);
  std::this_thread::sleep_for(2s);
  link(1, true);
  const std::int64_t up_ns = epoch_ns();
  expect_clean_exit("plant", 40s);
  expect_clean_exit("recorder", 30s);
  rec::RunReader r(db());
  const auto cmds = r.commands("mh");
  std::set<std::int64_t> missed_at;
  for (const auto& e : r.events("mh"))
    if (e.kind == "deadline_miss" && e.source == "plant") missed_at.insert(e.step);
  // After the link is up: the first command blending all four regions, and the first that was
  // also applied at its own step (the recovery).
  std::optional<std::int64_t> full_ns, recovered_ns;
  for (const auto& c : cmds) {
    if (!c.times || c.times->src_ns <= up_ns || c.regions_mask != 0x0F || c.degraded) continue;
    if (!full_ns) {
      full_ns = c.times->src_ns;
      std::cout << "realtime: first full command " << (*full_ns - up_ns) / 1e6 << " ms after link up (step " << c.step
                << ")\n";
    }
    if (!missed_at.count(c.step)) {
      recovered_ns = c.times->src_ns;
      std::cout << "realtime recovery: " << (*recovered_ns - up_ns) / 1e6 << " ms from link up to the first on-time "
                << "full command (step " << c.step << ")\n";
      break;
    }
  }
  EXPECT_TRUE(recovered_ns) << "no on-time full command after the link came back";
  ASSERT_GT(cmds.size(), 100u);
  std::size_t degraded = 0;
  for (const auto& c : cmds) degraded += c.degraded ? 1 : 0;
  EXPECT_GE(degraded, 5u) << "the cut was not seen by the blender";
  // Recovered: the last 20 commands blend all four regions again (one late region allowed for
  // scheduling jitter of 8 processes on 2 cores; during the cut every command missed them all).
  std::size_t full = 0;
  for (std::size_t k = cmds.size() - 20; k < cmds.size(); ++k) full += cmds[k].regions_mask == 0x0F && !cmds[k].degraded;
  EXPECT_GE(full, 18u) << "the run did not recover after the link came back";
  std::size_t misses = 0;
  for (const auto& e : r.events("mh")) misses += e.kind == "deadline_miss" ? 1 : 0;
  EXPECT_GE(misses, 5u) << "no deadline_miss events recorded";
}

// The workers' link cut for 2 s mid-run: the run pauses, resumes and loses nothing. Recovery
// time: from the link coming back to the first state the plant published after it (the step
// that was waiting completed), by its source time.
TEST_F(Multihost, LockstepCutLinkPausesAndResumesWithoutLosingAStep) {
  const std::size_t n = 3000;
  start_system(Discovery::simple, {"--participant-lease-ms", "5000"}, {"--steps", std::to_string(n), "--step-timeout", "20"});
  ASSERT_TRUE(wait_recorded(300, 40s)) << "the run did not start";
  link(1, false);
  std::this_thread::sleep_for(300ms);
  const std::size_t during = recorded_states();
  std::this_thread::sleep_for(1700ms);
  const std::size_t later = recorded_states();
  link(1, true);
  const std::int64_t up_ns = epoch_ns();
  EXPECT_EQ(during, later) << "the lockstep run advanced with its workers cut off";
  expect_clean_exit("plant", 60s);
  expect_clean_exit("recorder", 30s);
  rec::RunReader r(db());
  auto info = r.find_run("mh");
  ASSERT_TRUE(info);
  EXPECT_TRUE(info->complete);
  const auto st = r.plant_state("mh");
  ASSERT_EQ(st.size(), n);
  for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(st[k].step, static_cast<int64_t>(k));
  EXPECT_EQ(r.commands("mh").size(), n);
  EXPECT_EQ(r.local_control("mh").size(), 4 * n);
  for (const auto& e : r.events("mh")) EXPECT_NE(e.kind, "fault") << e.text;
  const auto resumed = std::find_if(st.begin(), st.end(), [&](const auto& s) { return s.times && s.times->src_ns > up_ns; });
  ASSERT_NE(resumed, st.end()) << "no state published after the link came back";
  std::cout << "lockstep recovery: " << (resumed->times->src_ns - up_ns) / 1e6 << " ms from link up to state "
            << resumed->step << " (the run had stopped at state " << resumed->step - 1 << ")\n";
}

// Lockstep across an impaired link (A's traffic both ways: 1 ms +- 20 %, 5 % loss): reliability
// repairs every loss, so the run equals the one-host run to 1e-12 and loses nothing.
TEST_F(Multihost, LockstepAcrossAnImpairedLinkEqualsOneHost) {
  if (const std::string why = impair_skip_reason(); !why.empty()) GTEST_SKIP() << why;
  ASSERT_EQ(impair(0, "--delay-ms 1 --jitter 0.2 --loss 5 --seed 24 --rt-priority 10"), 0);
  start_system(Discovery::simple, {}, {});
  expect_clean_exit("plant", 60s);
  expect_clean_exit("recorder", 30s);
  const auto did = lift(0);
  ASSERT_FALSE(did.empty()) << "impair.sh lift printed no figures:\n" << did.text;
  std::cout << "impairer: " << did.at("packets") << " packets, dropped " << did.at("dropped") << ", reordered "
            << did.at("reordered") << "\n";
  EXPECT_GT(did.at("dropped"), 0) << "the impairment did not reach the loop";
  expect_equal_to_reference(db());
}

namespace {
// The Wilson interval of k of n, in %, at the two-sided level 1e-5 (z = 4.417173): the
// impairer's drops vary with the packets' count and order, and an interval that must contain the
// asked rate fails as often as its level says when the impairer is right (1 run in 20 at 95 %).
std::pair<double, double> loss_interval_pct(double k, double n) {
  const auto i = tsmpc::netimpair::wilson(static_cast<uint64_t>(k), static_cast<uint64_t>(n), 4.417173);
  return {100 * i.lo, 100 * i.hi};
}
}  // namespace

// 5 ms +- 20 % (uniform) and 5 % loss on A's link, both directions, then lifted. The probe sends
// 2000 datagrams each way 1 ms apart: the median one-way delay is at least the hold's median
// (5 ms, less 0.1 ms: the sample median of 2000 draws of U(4, 6) has a standard error of 0.02 ms),
// none arrives sooner than 4 ms, the impairer's own hold (at realtime priority) has its median
// within 0.5 ms of 5 ms, each direction's loss interval (loss_interval_pct) contains 5 %, and every
// datagram lost is one tsmpc-impair dropped and every one received one it held. The one-way
// delay's excess over the hold (the probe's and the queue reader's wake-ups: 0.2-0.7 ms on an idle
// VM, past 1 ms under the test suite's load) is printed, not bounded: it is the host's scheduling,
// not the impairment. Lifted: no loss and a median under 0.5 ms.
TEST_F(Multihost, ImpairedLinkDelaysAndDropsAsAsked) {
  if (const std::string why = impair_skip_reason(); !why.empty()) GTEST_SKIP() << why;
  const auto before = probe(0, 1, 200);
  ASSERT_EQ(before.at("lost"), 0) << "the link drops without impairment";
  ASSERT_EQ(impair(0, "--delay-ms 5 --jitter 0.2 --loss 5 --seed 24 --rt-priority 10"), 0);
  const auto out = probe(0, 1, 2000), in = probe(1, 0, 2000);
  const auto did = lift(0);
  for (const auto* p : {&out, &in}) {
    const auto& m = *p;
    const char* dir = p == &out ? "A -> B" : "B -> A";
    std::cout << dir << ": delay p50 " << m.at("delay_ms_p50") << " ms p99 " << m.at("delay_ms_p99") << " min "
              << m.at("delay_ms_min") << " max " << m.at("delay_ms_max") << ", loss " << m.at("loss_pct") << " % ["
              << m.at("loss_pct_lo95") << ", " << m.at("loss_pct_hi95") << "], reordered " << m.at("reordered") << "\n";
    EXPECT_EQ(m.at("sent"), 2000);
    EXPECT_GE(m.at("delay_ms_p50"), 4.9) << dir;
    EXPECT_GE(m.at("delay_ms_min"), 4.0) << dir;
    const auto ci = loss_interval_pct(m.at("lost"), m.at("sent"));
    EXPECT_LE(ci.first, 5.0) << dir;
    EXPECT_GE(ci.second, 5.0) << dir;
    EXPECT_GT(m.at("reordered"), 0) << dir << ": +-1 ms jitter on packets 1 ms apart reorders some";
    EXPECT_EQ(m.at("duplicates"), 0) << dir;
  }
  ASSERT_FALSE(did.empty()) << "impair.sh lift printed no figures:\n" << did.text;
  EXPECT_EQ(did.at("packets"), 4000) << "the impairer saw other packets than the probe's";
  EXPECT_EQ(did.at("dropped"), out.at("lost") + in.at("lost"));
  EXPECT_EQ(did.at("delayed"), out.at("received") + in.at("received"));
  EXPECT_EQ(did.at("kernel_queue_dropped"), 0);
  EXPECT_GE(did.at("hold_ms_min"), 4.0);
  EXPECT_NEAR(did.at("hold_ms_p50"), 5.0, 0.5);
  for (const auto* p : {&out, &in})
    std::cout << (p == &out ? "A -> B" : "B -> A") << ": one-way delay p50 over the hold's "
              << p->at("delay_ms_p50") - did.at("hold_ms_p50") << " ms\n";
  const auto after = probe(0, 1, 500);
  EXPECT_EQ(after.at("lost"), 0) << "lifted, the link still drops";
  EXPECT_LT(after.at("delay_ms_p50"), 0.5) << "lifted, the link still delays";
  // Lifted is lifted: nothing of the impairment is left in A.
  EXPECT_NE(sh("ip netns exec " + ns("a") + " iptables -t mangle -S TSMPC_IMPAIR_OUT"), 0);
  EXPECT_EQ(out_of(impair_cmd("status", 0)), "tsmpc-impair not running\n");
  EXPECT_EQ(out_of(impair_cmd("lift", 0) + " >/dev/null 2>&1; echo $?"), "0\n") << "a second lift is not a no-op";
  EXPECT_FALSE(fs::exists("/run/tsmpc-impair/" + ns("a"))) << "its state directory is left";
}

// A value tsmpc-impair cannot apply: named, non-zero, and nothing applied.
TEST_F(Multihost, ImpairRefusesBadValuesByName) {
  if (const std::string why = impair_skip_reason(); !why.empty()) GTEST_SKIP() << why;
  for (const char* bad : {"--loss 100", "--jitter 1.5", "--delay-ms -1", "--jitter-dist cauchy"}) {
    const std::string opt = std::string(bad).substr(0, std::string(bad).find(' '));
    const std::string text = out_of(impair_cmd("apply", 0) + " " + bad + " 2>&1; echo rc=$?");
    EXPECT_NE(text.find(opt), std::string::npos) << bad << ": " << text;
    EXPECT_EQ(text.find("rc=0"), std::string::npos) << bad << ": " << text;
    EXPECT_EQ(out_of(impair_cmd("status", 0)), "tsmpc-impair not running\n") << bad;
    EXPECT_FALSE(fs::exists("/run/tsmpc-impair/" + ns("a"))) << bad << ": its state directory is left";
  }
  const std::string text = out_of("TSMPC_IMPAIR=" + kBin + "/tsmpc-impair " + kSrc +
                                  "/scripts/impair.sh apply --netns no-such-ns-h24 2>&1; echo rc=$?");
  EXPECT_NE(text.find("no-such-ns-h24"), std::string::npos) << text;
  EXPECT_EQ(text.find("rc=0"), std::string::npos) << text;
}

namespace {

// What a realtime run did, from its recording: the largest output error over the run and over its
// last `tail` steps, per output (y_i = x_true[2 i], rad).
struct LoopFigures {
  std::size_t states = 0, commands = 0, degraded = 0;
  std::map<std::string, std::size_t> events;  // by kind
  std::array<double, 3> max_error{}, tail_error{};
  std::array<double, 3> overshoot{};  // max (y_i - y_des_i) / y_des_i: beyond the reference, as a fraction of it
};

LoopFigures loop_figures(const rec::RunReader& r, std::size_t tail) {
  LoopFigures f;
  const auto st = r.plant_state("mh");
  const auto cmds = r.commands("mh");
  f.states = st.size();
  f.commands = cmds.size();
  for (const auto& c : cmds) f.degraded += c.degraded ? 1 : 0;
  for (const auto& e : r.events("mh")) ++f.events[e.kind];
  for (std::size_t k = 0; k < st.size(); ++k)
    for (std::size_t i = 0; i < 3; ++i) {
      const double e = std::abs(st[k].x_true[2 * i] - st[k].ydes[i]);
      f.max_error[i] = std::max(f.max_error[i], e);
      if (k + tail >= st.size()) f.tail_error[i] = std::max(f.tail_error[i], e);
      if (st[k].ydes[i] != 0)
        f.overshoot[i] = std::max(f.overshoot[i], (st[k].x_true[2 * i] - st[k].ydes[i]) / st[k].ydes[i]);
    }
  return f;
}


std::ostream& operator<<(std::ostream& o, const LoopFigures& f) {
  o << f.states << " states, " << f.commands << " commands, " << f.degraded << " degraded;";
  for (const auto& [k, n] : f.events) o << " " << k << " " << n;
  o << "; max |y - y_des| " << f.max_error[0] << " " << f.max_error[1] << " " << f.max_error[2] << ", over the tail "
    << f.tail_error[0] << " " << f.tail_error[1] << " " << f.tail_error[2] << "; overshoot " << f.overshoot[0] << " "
    << f.overshoot[1] << " " << f.overshoot[2];
  return o;
}

}  // namespace

// Realtime at 10 ms with A's outgoing traffic (the state and estimate the controllers need)
// held 5 ms +- 20 % (uniform) and 5 % of it dropped. The blender blends 0.4 P after a step's first
// sample: with its default 0.6 P that sample's 5 ms in transit leave no time for the command to
// reach the plant in its period. 1000 steps (10 s): the run completes, every input the plant
// applied is the recorded command or a documented hold (the actuation check), and the outputs
// stay bounded: within 2 |y_des| of the reference over the run (measured: overshoot up to
// 0.72 |y_des| on theta) and within 0.05 rad (phi, theta) and 0.4 rad (psi) over the last 100
// steps (measured: at most 0.02 rad; at 5 s theta was still 0.36 rad off in one run of ten). A
// command that arrives after its period is counted late and is not applied at its step.
TEST_F(Multihost, RealtimeDelayJitterLossOnThePlantHostSurvives) {
  if (const std::string why = impair_skip_reason(); !why.empty()) GTEST_SKIP() << why;
  ASSERT_EQ(impair(0, "--direction egress --delay-ms 5 --jitter 0.2 --loss 5 --seed 24 --rt-priority 10"), 0);
  system_ = tsmpc::test::system_with_ts(kSystem, "0.01", dir_);
  service_args_["blender"] = {"--deadline", "0.4"};
  const std::size_t n = 1000;
  start_system(Discovery::simple, {"--mode", "realtime", "--period", "0.01", "--participant-lease-ms", "2000"},
               {"--steps", std::to_string(n)});
  expect_clean_exit("plant", 60s);
  expect_clean_exit("recorder", 30s);
  expect_every_written_sample_recorded(n);
  const auto did = lift(0);
  ASSERT_FALSE(did.empty()) << "impair.sh lift printed no figures:\n" << did.text;
  // The impairment was applied as asked, to the loop's own traffic.
  const auto ci = loss_interval_pct(did.at("dropped"), did.at("packets"));
  std::cout << "impairer: " << did.at("packets") << " packets, dropped " << did.at("dropped_pct") << " % [" << ci.first
            << ", " << ci.second << "], hold p50 " << did.at("hold_ms_p50") << " ms p99 " << did.at("hold_ms_p99")
            << " max " << did.at("hold_ms_max") << ", reordered " << did.at("reordered") << "\n";
  EXPECT_GT(did.at("packets"), 1000);
  EXPECT_LE(ci.first, 5.0);
  EXPECT_GE(ci.second, 5.0);
  EXPECT_NEAR(did.at("hold_ms_p50"), 5.0, 0.5);
  rec::RunReader r(db());
  auto info = r.find_run("mh");
  ASSERT_TRUE(info);
  const auto f = loop_figures(r, 100);
  std::cout << "loop: " << f << "\n";
  // Every state is recorded (the recorder's readers are reliable and the writers hold 1 s of
  // samples for their repair), and every command the plant applied: the actuation check finds
  // each applied input (u_prev of state k + 1) in the recorded command k or a documented hold.
  EXPECT_EQ(f.states, n) << "states lost by the recording";
  EXPECT_GT(f.degraded, 0u) << "the impairment did not reach the loop";
  const auto act = tsmpc::analysis::check_actuation(r, "mh");
  EXPECT_EQ(act.checked, static_cast<std::int64_t>(f.states) - 1);
  EXPECT_TRUE(act.ok()) << act.mismatches.size() << " applied inputs are not in the recording, the first at step "
                        << act.mismatches.front().step << ": " << act.mismatches.front().why;
  std::cout << "actuation: " << act.checked << " checked, " << act.holds << " documented holds\n";
  // Jitter reorders and delays commands past their period: each one the plant counted late
  // (a late_sample event at its step j) had missed its period (a deadline_miss at j), so it was
  // never applied at its own step.
  std::set<std::int64_t> missed;
  std::vector<std::int64_t> late;
  for (const auto& e : r.events("mh")) {
    if (e.source != "plant") continue;
    if (e.kind == "deadline_miss") missed.insert(e.step);
    if (e.kind == "late_sample") late.push_back(e.step);
  }
  EXPECT_GT(late.size(), 0u) << "no command arrived after its period";
  for (const auto j : late) EXPECT_TRUE(missed.count(j)) << "u(" << j << ") counted late but not missed at its step";
  std::cout << "plant: " << late.size() << " late commands, " << missed.size() << " missed periods\n";
  // Nor later: a missed period k holds the input applied at k - 1 (u_prev of state k), never a
  // late command.
  const auto st = r.plant_state("mh");
  for (std::size_t k = 1; k + 1 < st.size(); ++k)
    if (missed.count(st[k].step))
      EXPECT_EQ(st[k + 1].u_prev, st[k].u_prev) << "step " << st[k].step << " missed its period and applied "
                                                  << "another input than the one it held";
  const std::array<double, 3> tail_bound{0.05, 0.05, 0.4};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_LE(f.max_error[i], 2 * std::abs(st.back().ydes[i])) << "y" << i + 1 << " left its bound";
    EXPECT_LE(f.tail_error[i], tail_bound[i]) << "y" << i + 1 << " over the last 100 steps";
  }
}

// 20 % loss on A's link (both directions) from step 100 to step 300 of a realtime run at 50 ms (a
// host stall of this machine's worst wake-up lateness, 19.8 ms, is under half a period, so what
// the recovery count sees is the loss, not the host; at 10 ms beside two CPU hogs 336 and 317 of
// 600 periods were missed and 85 and 94 of the last 100 blends were full): the loop degrades
// (degraded commands and deadline_miss events recorded) and recovers once it is lifted (of the
// last 100 steps, at least 95 have a command blending all four regions).
TEST_F(Multihost, RealtimeHeavyLossDegradesAndBlendingRecovers) {
  if (const std::string why = impair_skip_reason(); !why.empty()) GTEST_SKIP() << why;
  system_ = tsmpc::test::system_with_ts(kSystem, "0.05", dir_);
  const std::size_t n = 600;
  start_system(Discovery::simple, {"--mode", "realtime", "--period", "0.05", "--participant-lease-ms", "2000"},
               {"--steps", std::to_string(n)});
  ASSERT_TRUE(wait_recorded(100, 40s)) << "the run did not start";
  ASSERT_EQ(impair(0, "--loss 20 --seed 24 --rt-priority 10"), 0);
  ASSERT_TRUE(wait_recorded(300, 40s)) << "the run stalled under loss";
  const auto did = lift(0);
  expect_clean_exit("plant", 60s);
  expect_clean_exit("recorder", 30s);
  expect_every_written_sample_recorded(n);
  ASSERT_FALSE(did.empty()) << "impair.sh lift printed no figures:\n" << did.text;
  const auto ci = loss_interval_pct(did.at("dropped"), did.at("packets"));
  std::cout << "impairer: " << did.at("packets") << " packets, dropped " << did.at("dropped_pct") << " % [" << ci.first
            << ", " << ci.second << "]\n";
  EXPECT_LE(ci.first, 20.0);
  EXPECT_GE(ci.second, 20.0);
  rec::RunReader r(db());
  const auto f = loop_figures(r, 100);
  std::cout << "loop: " << f << "\n";
  // Printed: the recorder's own account (the blender closes steps it cannot blend, so commands
  // are missing by design under 20 % loss).
  for (const auto& e : r.events("mh"))
    if (e.kind == "recording_incomplete") std::cout << "recorder: " << e.text << "\n";
  const auto cmds = r.commands("mh");
  std::size_t degraded_during = 0, full_after = 0;
  for (const auto& c : cmds) {
    if (c.step >= 100 && c.step < 300) degraded_during += c.degraded ? 1 : 0;
    if (c.step >= static_cast<std::int64_t>(n) - 100) full_after += c.regions_mask == 0x0F && !c.degraded;
  }
  std::cout << "degraded under loss " << degraded_during << " of 200, full blends in the last 100 " << full_after << "\n";
  EXPECT_GE(degraded_during, 20u) << "20 % loss was not seen by the blender";
  EXPECT_GE(f.events.count("deadline_miss") ? f.events.at("deadline_miss") : 0, 10u);
  EXPECT_GE(full_after, 95u) << "the loop did not recover after the loss was lifted";
  // The outputs recover too, within the survival test's tail bounds (measured: phi and theta
  // below 1e-8 rad, psi 0.012-0.035 rad over the last 100 steps, 5 runs).
  const std::array<double, 3> tail_bound{0.05, 0.05, 0.4};
  for (std::size_t i = 0; i < 3; ++i)
    EXPECT_LE(f.tail_error[i], tail_bound[i]) << "y" << i + 1 << " over the last 100 steps";
  EXPECT_TRUE(tsmpc::analysis::check_actuation(r, "mh").ok());
}

// `pct` % of host i's outgoing UDP (every interface: also the plant's states to the estimator
// beside it) dropped by the kernel (nftables, numgen random), not by the project's impairer: the
// recorder holds every sample that a service wrote, each topic against the writers' own counts,
// while the loop's readers stay best effort (the realtime default). Measured: at 5 %, 100 steps
// at 0.1 s, 95 memberships and 383 local controls written (the rest of the steps' states never
// reached the estimator or the workers), every one recorded; at 20 %, 500 steps at 20 ms, 407 and
// 1567, every one recorded. Parameterised over (loss %, steps, period).
class MultihostLoss : public Multihost, public ::testing::WithParamInterface<std::tuple<int, int, double>> {
 protected:
  void drop_egress(int i, int pct) {
    const std::string n = "ip netns exec " + ns(host(i)) + " nft ";
    ASSERT_EQ(sh(n + "add table inet tsmpc_loss"), 0);
    ASSERT_EQ(sh(n + "'add chain inet tsmpc_loss out { type filter hook output priority 0; policy accept; }'"), 0);
    ASSERT_EQ(sh(n + "add rule inet tsmpc_loss out meta l4proto udp numgen random mod 100 lt " +
                 std::to_string(pct) + " counter drop"),
              0);
  }
  std::string dropped(int i) { return out_of("ip netns exec " + ns(host(i)) + " nft list table inet tsmpc_loss"); }
};

TEST_P(MultihostLoss, RecordsEverySampleWritten) {
  if (sh("command -v nft") != 0) GTEST_SKIP() << "nft (nftables) is not installed";
  const auto [pct, steps, period] = GetParam();
  std::ostringstream ts;
  ts << period;
  system_ = tsmpc::test::system_with_ts(kSystem, ts.str(), dir_);
  drop_egress(0, pct);
  start_system(Discovery::simple, {"--mode", "realtime", "--period", ts.str(), "--participant-lease-ms", "2000"},
               {"--steps", std::to_string(steps)});
  expect_clean_exit("plant", 120s);
  expect_clean_exit("recorder", 60s);
  std::cout << "nft on A: " << dropped(0) << "\n";
  expect_every_written_sample_recorded(static_cast<std::size_t>(steps));
  // And the recorder says so: complete, against what the writers told it they wrote.
  rec::RunReader r(db());
  int complete = 0;
  for (const auto& e : r.events("mh"))
    if (e.kind == "recording_complete" && e.source == "recorder") ++complete;
  EXPECT_EQ(complete, 1) << "the recorder's verdict is not recording_complete";
}

INSTANTIATE_TEST_SUITE_P(Nftables, MultihostLoss,
                         ::testing::Values(std::make_tuple(5, 100, 0.1), std::make_tuple(20, 500, 0.02)),
                         [](const auto& p) {
                           return "loss" + std::to_string(std::get<0>(p.param)) + "pct_" +
                                  std::to_string(std::get<1>(p.param)) + "steps";
                         });
