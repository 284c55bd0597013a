// The deployment table (common/deploy/deployment.hpp) and the two files that restate it:
// deploy/compose.yaml (parsed with tsmpc-launch's own parser) and the permissions that
// deploy/security/init.sh generates. Changing one without the others fails here.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/service.hpp>

#include "compose.hpp"
#include "deploy/deployment.hpp"

namespace fs = std::filesystem;
namespace deploy = tsmpc::deploy;
namespace launch = tsmpc::launch;
namespace tdds = tsmpc::dds;

namespace {

const std::string kSrc = TSMPC_SOURCE_DIR;

std::string read_file(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::set<std::string> names(const std::vector<deploy::Instance>& v) {
  std::set<std::string> out;
  for (const auto& i : v) out.insert(i.name);
  return out;
}

// The value after `flag` in argv, or "".
std::string arg_after(const std::vector<std::string>& argv, const std::string& flag) {
  const auto it = std::find(argv.begin(), argv.end(), flag);
  return it != argv.end() && it + 1 != argv.end() ? *(it + 1) : std::string();
}

// The deployment instance a compose service runs: its program in the table, the region of a
// per-region service from --region.
std::string instance_of(const launch::Service& s) {
  const auto argv = s.argv();
  if (argv.empty()) return "";
  const deploy::Service* svc = deploy::service_of_executable(fs::path(argv.front()).filename().string());
  if (!svc) return "";
  return svc->per_region ? std::string(svc->name) + "-" + arg_after(argv, "--region") : std::string(svc->name);
}

}  // namespace

// The start-up counts as docs/topics.md states them: the plant waits for the READY of the seven
// other services and for six state readers (estimator, 4 workers, recorder; the blender reads
// none); the estimator and each worker for 2 readers (blender, recorder); the blender for 2
// command readers (plant, recorder) and 4 local-control writers.
TEST(Deployment, StartUpCountsFollowFromWhoReadsWhat) {
  EXPECT_EQ(deploy::loop_readers(deploy::topic::plant_state), 6);
  EXPECT_EQ(deploy::loop_readers(deploy::topic::membership), 2);
  EXPECT_EQ(deploy::loop_readers(deploy::topic::local_control), 2);
  EXPECT_EQ(deploy::loop_readers(deploy::topic::command), 2);
  EXPECT_EQ(deploy::loop_writers(deploy::topic::local_control), deploy::kRegions);
  for (const char* t : deploy::kLoopTopics) EXPECT_GE(deploy::loop_writers(t), 1) << t;
  EXPECT_EQ(deploy::join(deploy::ready_wait_list("plant")),
            "recorder,estimator,mpc-worker-1,mpc-worker-2,mpc-worker-3,mpc-worker-4,blender");
  // The writer each loop topic obeys, one service per topic.
  EXPECT_STREQ(deploy::loop_writer(deploy::topic::plant_state)->name, "plant");
  EXPECT_STREQ(deploy::loop_writer(deploy::topic::membership)->name, "estimator");
  EXPECT_STREQ(deploy::loop_writer(deploy::topic::local_control)->name, "mpc-worker");
  EXPECT_STREQ(deploy::loop_writer(deploy::topic::command)->name, "blender");
  EXPECT_EQ(deploy::loop_writer(deploy::topic::run_event), nullptr);
  for (const char* t : deploy::kLoopTopics) {
    int writers = 0;
    for (const auto& s : deploy::kServices) writers += s.role == deploy::Role::loop && s.writes_topic(t);
    EXPECT_EQ(writers, 1) << t;
  }
}

// Every loop instance has its own participant id below the extra ids' range (qos.hpp); nothing
// else has a fixed one.
TEST(Deployment, ParticipantIdsAreDistinctAndBelowTheExtraOnes) {
  std::set<int> ids;
  for (const auto& i : deploy::instances(deploy::Role::loop)) {
    ASSERT_GE(i.participant_id, 0) << i.name;
    EXPECT_LT(i.participant_id, 8) << i.name;
    EXPECT_TRUE(ids.insert(i.participant_id).second) << i.name << ": participant id " << i.participant_id << " twice";
    EXPECT_EQ(deploy::participant_id("tsmpc-" + i.name), i.participant_id);
    EXPECT_EQ(tdds::qos::participant_id("tsmpc-" + i.name), i.participant_id);
  }
  EXPECT_EQ(ids.size(), 8u);
  for (const char* other : {"tsmpc-bridge", "tsmpcctl-12", "tsmpc-mpc-worker-5", "mpc-worker-1", "tsmpc-mpc-worker"})
    EXPECT_FALSE(deploy::participant_id(other)) << other;
}

// deploy/compose.yaml runs exactly the table: by default one process per loop instance, the
// observer only in a profile, per-region extras only in a profile and one per region; the
// plant starts after every service whose READY it waits for; no command overrides a count the
// table derives; the environment it passes is what the services map to options.
TEST(Deployment, ComposeFileRunsTheTable) {
  launch::LoadOptions lo;
  lo.profiles = {"*"};
  lo.read_dotenv = false;
  const launch::Project p = launch::load_compose_file(kSrc + "/deploy/compose.yaml", lo);
  std::map<std::string, std::string> compose_of;  // default instance -> compose service
  std::map<std::string, std::multiset<std::string>> by_profile;
  for (const auto& s : p.services) {
    const std::string inst = instance_of(s);
    const auto i = deploy::instance(inst);
    ASSERT_TRUE(i) << "compose service '" << s.name << "' runs '" << (s.argv().empty() ? "" : s.argv().front())
                   << "', no instance of the deployment table (deploy/deployment.hpp)";
    const auto argv = s.argv();
    for (const char* owned : {"--wait-for", "--expect-readers", "--expect-workers", "--participant-id"})
      EXPECT_EQ(std::count(argv.begin(), argv.end(), owned), 0)
          << s.name << " sets " << owned << ", which the deployment table derives";
    if (s.profiles.empty()) {
      EXPECT_EQ(i->service->role, deploy::Role::loop) << s.name << " runs by default but is no loop service";
      EXPECT_TRUE(compose_of.emplace(inst, s.name).second) << inst << " twice by default";
    } else {
      // Extra instances: an observer, or another instance of a per-region service (a standby).
      EXPECT_TRUE(i->service->role != deploy::Role::loop || i->service->per_region)
          << s.name << ": a second " << inst << " in profile " << s.profiles.front();
      for (const auto& prof : s.profiles) by_profile[prof].insert(inst);
    }
    // Environment: what the services map to options (service.hpp), or what Fast DDS reads itself.
    for (const auto& [k, v] : s.environment) {
      const bool mapped = std::any_of(std::begin(tdds::kEnvironmentOptions), std::end(tdds::kEnvironmentOptions),
                                      [&](const tdds::EnvironmentOption& e) { return k == e.variable; });
      EXPECT_TRUE(mapped || k == "FASTRTPS_DEFAULT_PROFILES_FILE")
          << s.name << " passes " << k << ", which no service reads (service.hpp kEnvironmentOptions)";
    }
  }
  std::set<std::string> defaults;
  for (const auto& [inst, name] : compose_of) defaults.insert(inst);
  EXPECT_EQ(defaults, names(deploy::instances(deploy::Role::loop)));
  for (const auto& [prof, insts] : by_profile)
    for (const auto& inst : insts) EXPECT_EQ(insts.count(inst), 1u) << "profile " << prof << " runs " << inst << " twice";
  for (const auto& o : deploy::instances(deploy::Role::observer))
    EXPECT_TRUE(std::any_of(by_profile.begin(), by_profile.end(), [&](const auto& kv) { return kv.second.count(o.name); }))
        << "the observer " << o.name << " is in no profile";
  // Start order: the plant's dependencies, transitively, cover its wait list.
  ASSERT_TRUE(compose_of.count("plant"));
  std::set<std::string> before;
  std::vector<std::string> todo{compose_of["plant"]};
  while (!todo.empty()) {
    const auto* s = p.find(todo.back());
    todo.pop_back();
    ASSERT_TRUE(s);
    for (const auto& d : s->depends_on)
      if (before.insert(d.service).second) todo.push_back(d.service);
  }
  for (const auto& w : deploy::ready_wait_list("plant"))
    EXPECT_TRUE(before.count(compose_of[w])) << "the plant waits for " << w << " but may start before it";
}

namespace {

using Rules = std::map<std::string, std::set<std::string>>;  // topic -> partitions
struct Permissions {
  Rules publish, subscribe;
};

// The <publish>/<subscribe> rules of a permissions.xml of init.sh.
Permissions parse_permissions(const std::string& xml) {
  Permissions p;
  const std::regex block("<(publish|subscribe)>([\\s\\S]*?)</\\1>");
  const std::regex topic("<topic>([^<]*)</topic>");
  const std::regex part("<partition>([^<]*)</partition>");
  for (std::sregex_iterator b(xml.begin(), xml.end(), block), e; b != e; ++b) {
    const std::string kind = (*b)[1], body = (*b)[2];
    std::set<std::string> parts;
    for (std::sregex_iterator q(body.begin(), body.end(), part); q != e; ++q) parts.insert((*q)[1]);
    for (std::sregex_iterator t(body.begin(), body.end(), topic); t != e; ++t) {
      auto& rules = kind == "publish" ? p.publish : p.subscribe;
      EXPECT_FALSE(rules.count((*t)[1])) << kind << " " << (*t)[1] << " twice";
      rules[(*t)[1]] = parts;
    }
  }
  return p;
}

Rules rules_of(const std::vector<deploy::Rule>& rs) {
  Rules out;
  for (const auto& r : rs) out[r.topic] = std::set<std::string>(r.partitions.begin(), r.partitions.end());
  return out;
}

}  // namespace

// deploy/security/init.sh grants every identity of the table exactly the topics it writes and
// reads (per-region writers in their region's partition), and nothing to anyone else.
TEST(Deployment, SecurityGrantsAreTheTable) {
  ASSERT_EQ(std::system("command -v openssl >/dev/null"), 0) << "openssl is needed by init.sh";
  char tmpl[] = "/tmp/tsmpc-deploy-XXXXXX";
  ASSERT_TRUE(::mkdtemp(tmpl));
  const fs::path dir = fs::path(tmpl) / "material";
  const std::string cmd = "bash " + kSrc + "/deploy/security/init.sh " + dir.string() + " --days 2 >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::set<std::string> identities;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && e.path().filename() != "ca") identities.insert(e.path().filename().string());
  EXPECT_EQ(identities, names(deploy::all_instances())) << "init.sh's identities are not the table's instances";
  for (const auto& g : deploy::grants()) {
    SCOPED_TRACE(g.identity);
    const fs::path f = dir / g.identity / "permissions.xml";
    ASSERT_TRUE(fs::exists(f)) << f;
    const Permissions p = parse_permissions(read_file(f));
    EXPECT_EQ(p.publish, rules_of(g.publish)) << "publish rules of " << g.identity;
    EXPECT_EQ(p.subscribe, rules_of(g.subscribe)) << "subscribe rules of " << g.identity;
  }
  std::error_code ec;
  fs::remove_all(tmpl, ec);
}
