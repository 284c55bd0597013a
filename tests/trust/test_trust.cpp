// Trust on the wire (docs/security.md, "Threats"): the default deployment keeps its traffic on
// this host, and a participant that is no part of it is never obeyed nor recorded as the run's
// data. Real processes over real DDS, a domain per test, synchronised on DDS events and process
// exits.
#include <arpa/inet.h>
#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <optional>
#include <set>

#include <nlohmann/json.hpp>

#include "analysis/analysis.hpp"
#include "proc/exit_code.hpp"
#include "system_fixture.hpp"

namespace {

const std::string kForeign = TSMPC_FOREIGN;

int sh(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }

// The local address ("a.b.c.d" or IPv6 text) of every inet socket of `pid`, with its protocol.
std::vector<std::string> inet_sockets(pid_t pid) {
  std::set<std::string> inodes;
  const std::string fd_dir = "/proc/" + std::to_string(pid) + "/fd";
  if (DIR* d = ::opendir(fd_dir.c_str())) {
    while (dirent* e = ::readdir(d)) {
      char target[256];
      const ssize_t n = ::readlink((fd_dir + "/" + e->d_name).c_str(), target, sizeof target - 1);
      if (n <= 0) continue;
      target[n] = 0;
      const std::string t = target;
      if (t.rfind("socket:[", 0) == 0) inodes.insert(t.substr(8, t.size() - 9));
    }
    ::closedir(d);
  }
  std::vector<std::string> out;
  for (const char* proto : {"udp", "udp6", "tcp", "tcp6"}) {
    std::ifstream f("/proc/" + std::to_string(pid) + "/net/" + proto);
    std::string line;
    std::getline(f, line);  // header
    while (std::getline(f, line)) {
      std::istringstream ls(line);
      std::string sl, local, remote, st, queues, timer, retr, uid, timeout, inode;
      ls >> sl >> local >> remote >> st >> queues >> timer >> retr >> uid >> timeout >> inode;
      if (!inodes.count(inode)) continue;
      const std::string hex = local.substr(0, local.find(':'));
      const int port = std::stoi(local.substr(local.find(':') + 1), nullptr, 16);
      char text[INET6_ADDRSTRLEN] = {};
      if (hex.size() == 8) {
        in_addr a{};
        a.s_addr = static_cast<uint32_t>(std::stoul(hex, nullptr, 16));  // /proc prints it in host order of the bytes
        ::inet_ntop(AF_INET, &a, text, sizeof text);
      } else {
        in6_addr a{};
        for (int w = 0; w < 4; ++w) {
          const uint32_t word = static_cast<uint32_t>(std::stoul(hex.substr(8 * w, 8), nullptr, 16));
          std::memcpy(&a.s6_addr[4 * w], &word, 4);
        }
        ::inet_ntop(AF_INET6, &a, text, sizeof text);
      }
      out.push_back(std::string(proto) + " " + text + ":" + std::to_string(port));
    }
  }
  return out;
}

bool on_loopback(const std::string& socket) {
  const std::string addr = socket.substr(socket.find(' ') + 1);
  return addr.rfind("127.", 0) == 0 || addr.rfind("::1:", 0) == 0;
}

// The value of "key=" in the foreign program's summary line ("foreign: writer=... participants=...").
std::string summary_field(const std::string& log, const std::string& key) {
  std::istringstream in(log);
  std::string line, found;
  while (std::getline(in, line))
    if (line.rfind("foreign: writer=", 0) == 0 && line.find(" participants=") != std::string::npos) found = line;
  std::istringstream tokens(found);
  for (std::string t; tokens >> t;)
    if (t.rfind(key + "=", 0) == 0) return t.substr(key.size() + 1);
  return {};
}

// The foreign commander's id (its ports): with Fast DDS's automatic id, a process's first
// participant takes id 0's ports, the plant's, before the plant starts (docs/operations.md, "A
// foreign participant on the deployment's host"). Within the ids the services' discovery reaches
// (qos::kLocalParticipantIds), outside the services' own.
constexpr int kForeignId = 54;

class Trust : public System {
 protected:
  // The foreign commander (tests/trust/foreign_participant.cpp): answers every state with a
  // full-torque command, offering a 1 ms deadline; READY ("intruder") once plant and recorder
  // matched its writer. Its READY starts nothing (only a service's own participant's does,
  // dds/run_events.hpp): the plant waits for the test's gate (kWaitForGate) instead, which
  // this test opens once it saw the intruder's READY (System::release_gate_after).
  void start_intruder() {
    procs_.push_back(std::make_unique<Process>(
        "foreign",
        std::vector<std::string>{kForeign, "--domain", std::to_string(domain_), "--attack", "--deadline-ms", "1",
                                 "--readers", "2", "--participant-id", std::to_string(kForeignId)},
        dir_ + "/foreign.log"));
  }
  static constexpr const char* kWaitForGate =
      "estimator,mpc-worker-1,mpc-worker-2,mpc-worker-3,mpc-worker-4,blender,recorder,gate";  // System::kGate
};

}  // namespace

// Only a service's own participant can say it is ready. A participant of the deployment announced
// as "impostor" writes a READY for "blender" before any service is up, and the blender is never
// started: the plant does not start the run; it times out (exit 3) naming the blender among the
// services not ready and saying that it ignored one event of a participant not announcing its source.
TEST_F(Trust, ReadyFromAnotherParticipantNeverStartsTheRun) {
  auto part = tdds::Participant::create(domain_, "impostor");
  tdds::Writer<msg::RunEvent> w(part, tdds::qos::run_event_writer());
  msg::RunEvent e;
  e.kind(msg::RunEventKind::EVENT_READY);
  e.source("blender");
  e.text("not the blender");
  ASSERT_TRUE(w.write(e));
  for (const auto& s : tsmpc::test::deployment(system_, db_)) {
    if (s.name == "blender") continue;
    auto args = common("lockstep", 0.0);
    if (s.name == "plant") *(std::find(args.begin(), args.end(), "--startup-timeout") + 1) = "8";
    start_service(s, args);
  }
  expect_exit("plant", static_cast<int>(tsmpc::ExitCode::startup_timeout), 60s);
  const std::string log = tsmpc::test::read_file(proc("plant").log_file());
  // Without the blender no service gets ready (each waits for its readers), so the list is long;
  // the blender is on it although a READY of "blender" came.
  const auto line = log.find("start-up timeout: not ready:");
  ASSERT_NE(line, std::string::npos) << log;
  EXPECT_NE(log.find(" blender; state readers", line), std::string::npos) << log;
  EXPECT_NE(log.find("; 1 events of participants not announcing their source ignored"), std::string::npos) << log;
}

// Point 1 of docs/security.md's threat table: with no profile at all, every socket of every
// service (and of this test's own observer) is bound to loopback; nothing listens on another
// interface and nothing joined a multicast group.
TEST_F(Trust, DefaultRealtimeRunBindsOnlyLoopback) {
  system_ = system_with_ts("0.01");
  start_system("realtime", 0.01, {"--steps", "300"});
  auto part = tdds::Participant::create(domain_, "observer");
  tdds::Reader<msg::Command> cr(
      part, tdds::qos::command_reader(tdds::Mode::realtime, std::chrono::milliseconds(10), tdds::qos::RealtimeLoop{}));
  tdds::Waiter w;
  w.attach(cr.condition());
  bool commanding = false;
  for (const auto until = std::chrono::steady_clock::now() + 60s; !commanding && std::chrono::steady_clock::now() < until;) {
    w.wait(until - std::chrono::steady_clock::now());
    msg::Command c;
    while (cr.take(c)) commanding = true;
  }
  ASSERT_TRUE(commanding) << "the run never commanded";
  std::vector<std::pair<std::string, pid_t>> who;
  for (const auto& p : procs_) who.emplace_back(p->name(), p->pid());
  who.emplace_back("test observer", ::getpid());
  int total = 0;
  for (const auto& [name, pid] : who) {
    const auto socks = inet_sockets(pid);
    if (name != "test observer") {
      EXPECT_FALSE(socks.empty()) << name << " has no inet socket (is it running?)";
    }
    for (const auto& s : socks) {
      ++total;
      EXPECT_TRUE(on_loopback(s)) << name << " has a socket off loopback: " << s;
    }
  }
  std::cerr << "inet sockets checked: " << total << "\n";
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
}

// A foreign participant on the same host, with our IDL and Fast DDS's defaults, answers every
// plant state with a command for the live run and step, full torque, offering a 1 ms deadline
// and automatic liveliness (it matches every command reader). The plant waits for it to be in
// place before the run starts. The run is the in-process loop bit for bit, the recording holds
// only the blender's commands, and the plant and the recorder each record one intrusion event
// naming the writer.
TEST_F(Trust, ForeignCommandsOnTheDefaultDeploymentAreNeverObeyed) {
  const std::string csv = dir_ + "/sim.csv";
  Process sim("sim", {kBin + "/tsmpc-sim", "--config", kSystem, "--out", csv, "--quiet"}, dir_ + "/sim.log");
  ASSERT_EQ(sim.wait(60s).value_or(-1), 0);
  start_intruder();
  start_system("lockstep", 0.0, {"--wait-for", kWaitForGate});
  release_gate_after("intruder");
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  ASSERT_EQ(proc("foreign").wait(30s).value_or(-1), 0) << "the foreign program did not see the run end";
  const std::string log = tsmpc::test::read_file(proc("foreign").log_file());
  const std::string writer = summary_field(log, "writer");
  ASSERT_FALSE(writer.empty()) << log;
  const int foreign_commands = std::atoi(summary_field(log, "commands").c_str());
  EXPECT_EQ(foreign_commands, 100) << "the intruder should have answered every state (missing: "
                                   << summary_field(log, "missing_steps") << ", first "
                                   << summary_field(log, "first_step") << ", last " << summary_field(log, "last_step")
                                   << "):\n" << log;
  EXPECT_GE(std::atoi(summary_field(log, "matched").c_str()), 2) << log;

  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, 100);
  expect_equal_to_sim(r, run, csv, qtw_model(), 0.0);  // commands included: none of the intruder's is in the table

  std::map<std::string, int> intrusions;  // source -> events naming the writer
  std::optional<nlohmann::json> plant_stop, recorder_done;
  for (const auto& e : r.events(run)) {
    if (e.kind == "intrusion" && e.text.find(writer) != std::string::npos) {
      ++intrusions[e.source];
      EXPECT_NE(e.text.find("tsmpc/command"), std::string::npos) << e.text;
      EXPECT_NE(e.text.find("'intruder'"), std::string::npos) << e.text;
      EXPECT_NE(e.text.find("announced: none"), std::string::npos) << e.text;
    }
    if (e.kind == "stop" && e.source == "plant") plant_stop = nlohmann::json::parse(e.text);
    if (e.kind == "ready" && e.source.find("intruder") != std::string::npos) {
      EXPECT_EQ(e.source, "foreign:intruder") << "an event is recorded as what it is";
    }
    if (e.kind == "recording_complete") recorder_done = nlohmann::json::parse(e.text);
  }
  EXPECT_EQ(intrusions["plant"], 1);
  EXPECT_EQ(intrusions["recorder"], 1);
  ASSERT_TRUE(plant_stop);
  EXPECT_GE(plant_stop->at("foreign_commands").get<int>(), 1) << plant_stop->dump();
  EXPECT_LE(plant_stop->at("foreign_commands").get<int>(), foreign_commands);
  ASSERT_TRUE(recorder_done) << "no recording_complete event";
  const int stored_apart = recorder_done->at("foreign_samples").at("command").get<int>();
  EXPECT_GE(stored_apart, 1) << recorder_done->dump();
  EXPECT_LE(stored_apart, foreign_commands);
  // And the plant applied exactly what the recording says (tsmpc-analyze report's check).
  const auto actuation = tsmpc::analysis::check_actuation(r, run);
  EXPECT_EQ(actuation.checked, 99);
  EXPECT_TRUE(actuation.ok()) << actuation.mismatches.size() << " mismatches";
}

// The same intruder against a realtime run (10 ms), where a matched command with the right step
// would be applied as it comes if it were admitted (theta would run away): no recorded command and
// no applied input is ever the intruder's, the vehicle follows its reference, and the intrusion is
// recorded.
TEST_F(Trust, ForeignCommandsInARealtimeRunAreNeverObeyed) {
  system_ = system_with_ts("0.01");
  start_intruder();
  start_system("realtime", 0.01, {"--steps", "300", "--wait-for", kWaitForGate});
  release_gate_after("intruder");
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  ASSERT_EQ(proc("foreign").wait(30s).value_or(-1), 0);
  const std::string log = tsmpc::test::read_file(proc("foreign").log_file());
  ASSERT_GE(std::atoi(summary_field(log, "commands").c_str()), 100) << log;
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  const std::vector<double> intruder{50.0, -50.0, 50.0};
  for (const auto& c : r.commands(run)) ASSERT_NE(c.u, intruder) << "an intruder's command was recorded at step " << c.step;
  const auto states = r.plant_state(run);
  ASSERT_EQ(states.size(), 300u);
  for (const auto& s : states) ASSERT_NE(s.u_prev, intruder) << "the plant applied the intruder's command at step " << s.step - 1;
  // The blended loop stays near its reference (1 rad steps; the intruder's full torque would
  // take an angle to hundreds of radians in 3 s).
  for (const auto& st : states)
    for (int i = 0; i < 3; ++i) ASSERT_LT(std::abs(st.x[2 * i] - st.ydes[i]), 1.5) << "axis " << i << " step " << st.step;
  EXPECT_TRUE(tsmpc::analysis::check_actuation(r, run).ok());
  int intrusions = 0;
  for (const auto& e : r.events(run)) intrusions += e.kind == "intrusion" && e.source == "plant";
  EXPECT_EQ(intrusions, 1);
}

// From another network namespace (another host, with its own /dev/shm) a participant with Fast
// DDS's defaults, told the host's address and the services' ports, discovers none of the
// default deployment's participants during a whole realtime run, while it does discover a
// participant of Fast DDS's defaults on the same host (the namespaces reach each other).
TEST_F(Trust, AnotherNetworkNamespaceCannotReachTheDefaultDeployment) {
  ASSERT_EQ(::geteuid(), 0u) << "needs root for `ip netns`";
  const int tag = static_cast<int>(::getpid() % 200) + 20;
  const std::string ns = "tsmpc-trust-" + std::to_string(::getpid());
  const std::string host_if = "ttr" + std::to_string(::getpid() % 100000) + "h";
  const std::string host_ip = "10.213." + std::to_string(tag) + ".1", ns_ip = "10.213." + std::to_string(tag) + ".2";
  ASSERT_EQ(sh("ip netns add " + ns), 0) << "`ip netns add` failed";
  struct NsGuard {
    std::string ns, host_if;
    ~NsGuard() {
      sh("ip link del " + host_if);
      sh("ip netns del " + ns);
    }
  } guard{ns, host_if};
  ASSERT_EQ(sh("ip link add " + host_if + " type veth peer name eth0 netns " + ns), 0);
  ASSERT_EQ(sh("ip addr add " + host_ip + "/30 dev " + host_if + " && ip link set " + host_if + " up"), 0);
  ASSERT_EQ(sh("ip -n " + ns + " addr add " + ns_ip + "/30 dev eth0 && ip -n " + ns + " link set eth0 up && ip -n " +
               ns + " link set lo up"),
            0);

  system_ = system_with_ts("0.01");
  start_system("realtime", 0.01, {"--steps", "300"});
  constexpr int kControlId = 40;  // the positive control's participant id (its ports)
  procs_.push_back(std::make_unique<Process>(
      "host-control",
      std::vector<std::string>{kForeign, "--domain", std::to_string(domain_), "--name", "host-control",
                               "--participant-id", std::to_string(kControlId)},
      dir_ + "/host-control.log"));
  // The unicast metatraffic port of participant id p on this domain: 7400 + 250 d + 10 + 2 p.
  auto port = [&](int id) { return std::to_string(7400 + 250 * domain_ + 10 + 2 * id); };
  std::string foreign = kForeign + " --domain " + std::to_string(domain_) + " --name ns-intruder --peer " + host_ip +
                        ":" + port(kControlId);
  for (int id = 0; id < 8; ++id) foreign += " --peer " + host_ip + ":" + port(id);  // the services' ports
  procs_.push_back(std::make_unique<Process>(
      "ns-intruder",
      std::vector<std::string>{"/usr/sbin/ip", "netns", "exec", ns, "/bin/sh", "-c",
                               "mount -t tmpfs tmpfs /dev/shm && exec " + foreign},
      dir_ + "/ns-intruder.log"));
  expect_clean_exit("plant");  // 3 s of a running deployment
  proc("ns-intruder").signal(SIGTERM);
  ASSERT_EQ(proc("ns-intruder").wait(30s).value_or(-1), 0);
  const std::string log = tsmpc::test::read_file(proc("ns-intruder").log_file());
  EXPECT_NE(log.find("discovered host-control"), std::string::npos)
      << "positive control failed: the namespace did not reach a default Fast DDS participant on the host:\n"
      << log;
  EXPECT_EQ(summary_field(log, "tsmpc_participants"), "0") << log;
  EXPECT_EQ(log.find("tsmpc-"), std::string::npos) << "a tsmpc participant was discovered:\n" << log;
  expect_clean_exit("recorder");
}

// A profile that reaches other hosts (deploy/fastdds/udp.xml) is refused, before anything is
// created or sent, unless DDS Security or --insecure-network says otherwise: exit 2 and a message
// naming the profile and both ways out. (The run with --insecure-network: Multihost tests.)
TEST_F(Trust, NetworkProfileWithoutSecurityOrInsecureNetworkIsRefused) {
  const std::string udp = std::string(TSMPC_SOURCE_DIR) + "/deploy/fastdds/udp.xml";
  ::setenv("FASTRTPS_DEFAULT_PROFILES_FILE", udp.c_str(), 1);
  Process& est = start("estimator", {"--domain", std::to_string(domain_), "--system", system_});
  ::unsetenv("FASTRTPS_DEFAULT_PROFILES_FILE");
  ASSERT_EQ(est.wait(30s).value_or(-1), 2);
  const std::string log = tsmpc::test::read_file(est.log_file());
  EXPECT_NE(log.find(udp), std::string::npos) << log;
  EXPECT_NE(log.find("--insecure-network"), std::string::npos) << log;
  EXPECT_NE(log.find("TSMPC_SECURITY_DIR"), std::string::npos) << log;
}
