// DDS Security of the distributed system: the secure profile (deploy/security/init.sh material,
// TSMPC_SECURITY_DIR) runs the default scenario to the plain result; a foreign CA is not matched;
// an identity without the right to publish commands cannot make the plant act; a tampered
// permissions file stops a service at start-up; security + Discovery Server is refused.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <regex>

#include <tsmpc/dds/security.hpp>

#include "process.hpp"
#include "recording/run_db.hpp"
#include "system_test.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using tsmpc::test::Process;

namespace {

using tsmpc::test::kBin;
using tsmpc::test::kSrc;
using tsmpc::test::kSystem;
const std::string kProbe = TSMPC_PROBE;
using Env = tsmpc::test::SystemTest::Env;

int run_cmd(const std::string& cmd) { return std::system(cmd.c_str()); }

// Security material shared by the suite: a good CA, a foreign CA, a rogue permissions CA.
std::string g_root;

class Security : public tsmpc::test::SystemTest {
 protected:
  static void SetUpTestSuite() {
    char tmpl[] = "/tmp/tsmpc-sec-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    g_root = tmpl;
    for (const char* d : {"good", "foreign", "rogue-ca"})
      ASSERT_EQ(run_cmd(kSrc + "/deploy/security/init.sh " + g_root + "/" + d + " >/dev/null"), 0) << d;
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(g_root, ec);
  }
  void SetUp() override {
    SystemTest::SetUp();
    if (HasFatalFailure()) return;
    second_domain_ = tsmpc::test::domain_for(name_ + ".second");  // the secure run beside the plain one
  }
  // Each test's directory is in the suite's, beside the security material.
  std::string make_dir() override {
    const std::string d = g_root + "/" + ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::error_code ec;
    fs::create_directories(d, ec);
    return ec ? std::string() : d;
  }
  void after_processes() override { tsmpc::test::clean_shm(second_domain_); }

  Process& service(const std::string& name, std::vector<std::string> args, int domain, const Env& env) {
    return start_service({name + "@" + std::to_string(domain), tsmpc::test::service_exe(name), std::move(args)},
                         {"--domain", std::to_string(domain), "--startup-timeout", "60"}, env);
  }
  // The eight services (lockstep, default scenario) on `domain`, started once: a secure start-up
  // that does not complete fails the test (no retry). Fast DDS 2.9.1 left one participant pair
  // unauthenticated in about half of the secure start-ups; common/dds serialises the racy
  // SecurityManager calls (security.cpp, docs/security.md). On failure, each distinct Fast DDS
  // warning/error of every service is printed once with its count.
  std::string run_system(int domain, const Env& env, const std::string& run_id) {
    const std::size_t first = procs_.size();
    const std::string db = run_once(domain, env, run_id);
    if (HasFailure()) {
      for (std::size_t i = first; i < procs_.size(); ++i) {
        std::map<std::string, int> said;
        std::istringstream log(tsmpc::test::read_file(procs_[i]->log_file()));
        for (std::string line; std::getline(log, line);) {
          const auto at = line.find(" Warning]") != std::string::npos ? line.find(" Warning]") : line.find(" Error]");
          if (at == std::string::npos) continue;
          const auto from = line.rfind('[', at);
          ++said[line.substr(from == std::string::npos ? 0 : from)];
        }
        for (const auto& [text, n] : said) std::cerr << "  " << procs_[i]->name() << " x" << n << ": " << text << "\n";
      }
    }
    return db;
  }
  std::string db_path(int domain, const Env& env) const {
    return dir_ + "/runs-" + std::to_string(domain) + (env.empty() ? "-plain" : "-secure") + ".db";
  }
  std::string run_once(int domain, const Env& env, const std::string& run_id) {
    const std::string db = db_path(domain, env);
    for (const auto& s : tsmpc::test::deployment(kSystem, db, {"--run-id", run_id})) service(s.name, s.args, domain, env);
    Process& plant = *procs_.back();  // started last
    auto rc = plant.wait(90s);
    EXPECT_TRUE(rc.has_value()) << "plant did not finish";
    if (rc) {
      EXPECT_EQ(*rc, 0) << "plant exit code";
    }
    for (auto& p : procs_)
      if (p->name() == "recorder@" + std::to_string(domain) && p->running()) {
        auto r = p->wait(30s);
        EXPECT_TRUE(r && *r == 0) << "recorder exit";
      }
    return db;
  }
  Env secure(const std::string& material = "good") const { return {{"TSMPC_SECURITY_DIR", g_root + "/" + material}}; }

  int second_domain_ = 0;
};

std::vector<tsmpc::recording::PlantStateRow> states_of(const std::string& db) {
  tsmpc::recording::RunReader r(db);
  auto runs = r.runs();
  EXPECT_EQ(runs.size(), 1u);
  if (runs.empty()) return {};
  EXPECT_TRUE(runs.front().complete);
  return r.plant_state(runs.front().run_id);
}

void expect_same_states(const std::vector<tsmpc::recording::PlantStateRow>& a,
                        const std::vector<tsmpc::recording::PlantStateRow>& b) {
  ASSERT_EQ(a.size(), 100u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].step, b[k].step);
    for (int i = 0; i < 6; ++i) ASSERT_NEAR(a[k].x[static_cast<std::size_t>(i)], b[k].x[static_cast<std::size_t>(i)], 1e-12) << "x" << i << " step " << k;
    for (int i = 0; i < 3; ++i) ASSERT_NEAR(a[k].u_prev[static_cast<std::size_t>(i)], b[k].u_prev[static_cast<std::size_t>(i)], 1e-12) << "u" << i << " step " << k;
  }
}

// "summary matched_max=M received=R refused=F" of a probe log.
struct Summary {
  int matched = -1;
  long received = -1, refused = -1;
  bool writer_refused = false;
};
Summary summary_of(const std::string& log) {
  Summary s;
  const std::string t = tsmpc::test::read_file(log);
  std::smatch m;
  if (std::regex_search(t, m, std::regex("summary matched_max=(\\d+) received=(\\d+) refused=(\\d+)"))) {
    s.matched = std::stoi(m[1]);
    s.received = std::stol(m[2]);
    s.refused = std::stol(m[3]);
  }
  s.writer_refused = t.find("writer-refused") != std::string::npos;
  return s;
}

}  // namespace

TEST_F(Security, SecureLockstepRunEqualsPlainRun) {
  const std::string plain = run_system(domain_, {}, "sec-plain");
  const std::string sec = run_system(second_domain_, secure(), "sec-secure");
  expect_same_states(states_of(plain), states_of(sec));
  tsmpc::recording::RunReader r(sec);
  const auto cmds = r.commands("sec-secure");
  ASSERT_EQ(cmds.size(), 100u);
  for (const auto& c : cmds) EXPECT_EQ(c.regions_mask, 0x0F);
  EXPECT_EQ(r.local_control("sec-secure").size(), 400u);
}

// The Fast DDS 2.9.1 start-up race workaround (common/dds/src/security.cpp) is in effect in this
// process and exported by every secure executable (otherwise libfastrtps calls its own code).
TEST(SecurityStartupRace, MatchingIsSerialisedInEveryExecutable) {
  EXPECT_TRUE(tsmpc::dds::security::startup_race_workaround_active());
  for (const std::string exe : {"tsmpc-plant", "tsmpc-estimator", "tsmpc-mpc-worker", "tsmpc-blender", "tsmpc-recorder",
                                "tsmpcctl", "tsmpc-bridge"}) {
    for (const char* sym : {"_ZN8eprosima8fastrtps4rtps8security15SecurityManager23match_builtin_endpointsERKNS1_20Par"
                            "ticipantProxyDataE",
                            "_ZN8eprosima8fastrtps4rtps8security15SecurityManager36match_builtin_key_exchange_endpoint"
                            "sERKNS1_20ParticipantProxyDataE"})
      EXPECT_EQ(run_cmd("nm -D --defined-only " + kBin + "/" + exe + " | grep -q " + sym), 0) << exe << " " << sym;
  }
  EXPECT_EQ(run_cmd("nm -D --defined-only " + kProbe + " | grep -q match_builtin_endpoints"), 0);
}

TEST_F(Security, ParticipantOfAnotherCaIsNotMatched) {
  const std::string d = std::to_string(domain_);
  auto id = [&](const std::string& material, const std::string& who) {
    Env e = secure(material);
    e["TSMPC_SECURITY_IDENTITY"] = who;
    return e;
  };
  Process& pub = spawn("pub", {kProbe, "pub-state", d, "8"}, id("good", "plant"));
  Process& good = spawn("good-reader", {kProbe, "sub-state", d, "7"}, id("good", "estimator"));
  Process& bad = spawn("foreign-reader", {kProbe, "sub-state", d, "7"}, id("foreign", "estimator"));
  // No credentials at all: a plain participant on the secure domain (unauthenticated ones are not
  // allowed by the governance).
  Process& plain = spawn("plain-reader", {kProbe, "sub-state", d, "7"});
  for (Process* p : {&pub, &good, &bad, &plain}) {
    auto rc = p->wait(30s);
    ASSERT_TRUE(rc && *rc == 0) << p->name();
  }
  const Summary sp = summary_of(pub.log_file()), sg = summary_of(good.log_file()), sb = summary_of(bad.log_file()),
                sn = summary_of(plain.log_file());
  // The legitimate reader matched and received during the same window: discovery worked.
  EXPECT_EQ(sg.matched, 1);
  EXPECT_GT(sg.received, 0);
  EXPECT_EQ(sb.matched, 0) << "a participant with a certificate of another CA was matched";
  EXPECT_EQ(sb.received, 0);
  EXPECT_EQ(sn.matched, 0) << "a participant without credentials was matched";
  EXPECT_EQ(sn.received, 0);
  EXPECT_EQ(sp.matched, 1) << "the writer matched more than the legitimate reader";
}

TEST_F(Security, IdentityWithoutCommandPermissionCannotCommandThePlant) {
  // (a) A valid identity whose permissions do not allow publishing commands: refused locally.
  Env ctl = secure();
  ctl["TSMPC_SECURITY_IDENTITY"] = "tsmpcctl";
  Process& local = spawn("tsmpcctl-command", {kProbe, "pub-command", std::to_string(domain_), "2", "x"}, ctl);
  auto rc = local.wait(30s);
  ASSERT_TRUE(rc && *rc == 0);
  EXPECT_TRUE(summary_of(local.log_file()).writer_refused) << "tsmpcctl could create a Command writer";
  // ... by access control (Fast DDS's builtin Access-Permissions), not by anything else.
  EXPECT_NE(tsmpc::test::read_file(local.log_file()).find("tsmpc/command topic not found in allow rule"), std::string::npos)
      << tsmpc::test::read_file(local.log_file());

  // (b) The same valid identity (stolen key) with permissions it signed itself (another
  // permissions CA) that grant everything, publishing wild commands for the run during the run.
  const std::string rogue = g_root + "/rogue";
  fs::create_directories(rogue + "/tsmpcctl");
  fs::copy_file(g_root + "/good/identity_ca.pem", rogue + "/identity_ca.pem", fs::copy_options::overwrite_existing);
  fs::copy_file(g_root + "/rogue-ca/permissions_ca.pem", rogue + "/permissions_ca.pem", fs::copy_options::overwrite_existing);
  fs::copy_file(g_root + "/rogue-ca/governance.smime", rogue + "/governance.smime", fs::copy_options::overwrite_existing);
  for (const char* f : {"cert.pem", "key.pem"})
    fs::copy_file(g_root + "/good/tsmpcctl/" + f, rogue + "/tsmpcctl/" + f, fs::copy_options::overwrite_existing);
  {
    std::ofstream x(rogue + "/tsmpcctl/permissions.xml");
    x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<dds><permissions><grant name=\"tsmpcctl\">"
         "<subject_name>CN=tsmpcctl,O=tsmpc</subject_name><validity><not_before>2000-01-01T00:00:00</not_before>"
         "<not_after>2099-01-01T00:00:00</not_after></validity><allow_rule><domains><id_range><min>0</min><max>232</max>"
         "</id_range></domains><publish><topics><topic>*</topic></topics></publish><subscribe><topics><topic>*</topic>"
         "</topics></subscribe></allow_rule><default>DENY</default></grant></permissions></dds>\n";
  }
  ASSERT_EQ(run_cmd("openssl smime -sign -in " + rogue + "/tsmpcctl/permissions.xml -text -out " + rogue +
                    "/tsmpcctl/permissions.smime -signer " + g_root + "/rogue-ca/ca/ca.pem -inkey " + g_root +
                    "/rogue-ca/ca/ca.key"),
            0);
  const int sd = second_domain_;
  Env intruder = secure("rogue");
  intruder["TSMPC_SECURITY_IDENTITY"] = "tsmpcctl";
  Process& wild = spawn("intruder", {kProbe, "pub-command", std::to_string(sd), "120", "sec-intruded"}, intruder);
  const std::string plain = run_system(domain_, {}, "sec-plain");
  const std::string sec = run_system(sd, secure(), "sec-intruded");
  wild.terminate();
  const std::string log = tsmpc::test::read_file(wild.log_file());
  EXPECT_NE(log.find("participant created"), std::string::npos) << log;
  EXPECT_EQ(log.find("matched 1"), std::string::npos) << "the intruder's command writer was matched:\n" << log;
  // Refused by the plant's access control: its permissions document is not signed by our CA.
  bool plant_refused = false;
  for (auto& p : procs_)
    if (p->name() == "plant@" + std::to_string(sd))
      plant_refused = tsmpc::test::read_file(p->log_file()).find("Error validating remote permissions") != std::string::npos;
  EXPECT_TRUE(plant_refused) << "the plant did not log Fast DDS's access-control refusal of the intruder";
  expect_same_states(states_of(plain), states_of(sec));
  tsmpc::recording::RunReader r(sec);
  const auto cmds = r.commands("sec-intruded");
  ASSERT_EQ(cmds.size(), 100u);  // the recorder saw the blender's commands only
  for (const auto& c : cmds) EXPECT_LT(std::abs(c.u[0]), 1e2);
}

TEST_F(Security, WorkerCannotSpeakForAnotherRegion) {
  const std::string d = std::to_string(domain_);
  Env w1 = secure(), bl = secure();
  w1["TSMPC_SECURITY_IDENTITY"] = "mpc-worker-1";
  bl["TSMPC_SECURITY_IDENTITY"] = "blender";
  Process& liar = spawn("worker1-claims-region2", {kProbe, "pub-local", d, "7", "2"}, w1);
  Process& reader = spawn("blender-reader", {kProbe, "sub-local", d, "6"}, bl);
  for (Process* p : {&liar, &reader}) {
    auto rc = p->wait(30s);
    ASSERT_TRUE(rc && *rc == 0) << p->name();
  }
  const Summary s = summary_of(reader.log_file());
  EXPECT_EQ(s.matched, 1);  // partition region-1 is the worker's right ...
  EXPECT_EQ(s.received, 0);  // ... but its region-2 samples are dropped
  EXPECT_GT(s.refused, 0);
}

TEST_F(Security, TamperedPermissionsStopTheServiceAtStartup) {
  const std::string t = dir_ + "/material";
  fs::copy(g_root + "/good", t, fs::copy_options::recursive);
  const std::string perm = t + "/plant/permissions.smime";
  std::string text = tsmpc::test::read_file(perm);
  const auto at = text.find("<topic>tsmpc/command</topic>");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 28, "<topic>tsmpc/*</topic>      ");  // grant itself every topic
  std::ofstream(perm, std::ios::trunc) << text;
  Process& plant = service("plant", {"--system", kSystem}, domain_,
                           {{"TSMPC_SECURITY_DIR", t}});
  auto rc = plant.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 1);
  const std::string log = tsmpc::test::read_file(plant.log_file());
  EXPECT_NE(log.find("cannot create the secure participant of identity 'plant'"), std::string::npos) << log;
  EXPECT_NE(log.find("DDS Security refused"), std::string::npos) << log;
}

TEST_F(Security, SecurityWithDiscoveryServerIsRefused) {
  for (const Env& extra : {Env{{"ROS_DISCOVERY_SERVER", "127.0.0.1:11811"}},
                           Env{{"FASTRTPS_DEFAULT_PROFILES_FILE", kSrc + "/deploy/fastdds/discovery-server.xml"}}}) {
    Env e = secure();
    e.insert(extra.begin(), extra.end());
    Process& plant = service("plant", {"--system", kSystem}, domain_, e);
    auto rc = plant.wait(30s);
    ASSERT_TRUE(rc.has_value());
    EXPECT_EQ(*rc, 1);
    const std::string log = tsmpc::test::read_file(plant.log_file());
    EXPECT_NE(log.find("cannot be combined with the Discovery Server in Fast DDS 2.9"), std::string::npos) << log;
    procs_.clear();
  }
}
