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
#include "engine.hpp"
#include "deploy/deployment.hpp"

namespace fs = std::filesystem;
namespace deploy = tsmpc::deploy;
namespace launch = tsmpc::launch;
namespace tdds = tsmpc::dds;

namespace {

const std::string kSrc = TSMPC_SOURCE_DIR;
const deploy::Deployment kFour(4);  // deploy/config/paper-step.yaml's model (qtw.yaml): 4 vertices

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

// deploy/compose.yaml with every profile, its regions `regions` whatever the system file; the
// system file asked for is kept in `asked`.
launch::Project compose_file(int regions, launch::Env env = {}, std::string* asked = nullptr) {
  launch::LoadOptions lo;
  lo.profiles = {"*"};
  lo.read_dotenv = false;
  lo.env = std::move(env);
  lo.regions_of = [regions, asked](const std::string& system) {
    if (asked) *asked = system;
    return regions;
  };
  return launch::load_compose_file(kSrc + "/deploy/compose.yaml", lo);
}

}  // namespace

// The start-up counts as docs/topics.md states them: the plant waits for the READY of the seven
// other services and for six state readers (estimator, 4 workers, recorder; the blender reads
// none); the estimator and each worker for 2 readers (blender, recorder); the blender for 2
// command readers (plant, recorder) and 4 local-control writers.
TEST(Deployment, StartUpCountsFollowFromWhoReadsWhat) {
  EXPECT_EQ(kFour.loop_readers(deploy::topic::plant_state), 6);
  EXPECT_EQ(kFour.loop_readers(deploy::topic::membership), 2);
  EXPECT_EQ(kFour.loop_readers(deploy::topic::local_control), 2);
  EXPECT_EQ(kFour.loop_readers(deploy::topic::command), 2);
  EXPECT_EQ(kFour.loop_writers(deploy::topic::local_control), 4);
  for (const char* t : deploy::kLoopTopics) EXPECT_GE(kFour.loop_writers(t), 1) << t;
  EXPECT_EQ(deploy::join(kFour.ready_wait_list("plant")),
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

// The table of a model with V vertices: V workers, whose states readers and READY the plant
// waits for, V local-control writers for the blender and the recorder.
TEST(Deployment, CountsAndNamesFollowTheModelsVertices) {
  for (int v : {1, 4, 16, 64}) {
    SCOPED_TRACE("V = " + std::to_string(v));
    const deploy::Deployment d(v);
    EXPECT_EQ(d.regions(), v);
    EXPECT_EQ(d.loop_readers(deploy::topic::plant_state), v + 2);
    EXPECT_EQ(d.loop_writers(deploy::topic::local_control), v);
    EXPECT_EQ(d.loop_readers(deploy::topic::local_control), 2);
    EXPECT_EQ(d.loop_writers(deploy::topic::command), 1);
    std::vector<std::string> expected{"recorder", "estimator"};
    for (int r = 1; r <= v; ++r) expected.push_back("mpc-worker-" + std::to_string(r));
    expected.push_back("blender");
    EXPECT_EQ(d.ready_wait_list("plant"), expected);
    expected.push_back("plant");
    std::vector<std::string> loop;
    for (const auto& i : d.instances(deploy::Role::loop)) loop.push_back(i.name);
    EXPECT_EQ(loop, expected);
    EXPECT_EQ(d.all_instances().size(), static_cast<std::size_t>(v + 6));  // + bridge, tsmpcctl
    const auto last = d.instance("mpc-worker-" + std::to_string(v));
    ASSERT_TRUE(last);
    EXPECT_EQ(last->region, v);
    EXPECT_FALSE(d.instance("mpc-worker-" + std::to_string(v + 1)));
    EXPECT_EQ(d.region_partitions().size(), static_cast<std::size_t>(v));
    EXPECT_EQ(d.region_partitions().back(), "region-" + std::to_string(v));
  }
  // Names are parsed for any region up to 64, without a leading zero.
  EXPECT_EQ(deploy::parse_instance("mpc-worker-16")->region, 16);
  EXPECT_EQ(deploy::parse_instance("mpc-worker-64")->region, 64);
  for (const char* bad : {"mpc-worker-65", "mpc-worker-0", "mpc-worker-016", "mpc-worker-", "mpc-worker-1x", "mpc-worker"})
    EXPECT_FALSE(deploy::parse_instance(bad)) << bad;
  // Outside 1..64: refused by name.
  for (int v : {0, 65}) {
    try {
      deploy::Deployment d(v);
      ADD_FAILURE() << v << " regions accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("1..64 regions"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("not " + std::to_string(v)), std::string::npos) << e.what();
    }
  }
}

// Every loop instance has its own participant id: plant 0, estimator 1, workers 2..V+1, blender
// V+2, recorder V+3 (V = 4: blender 6, recorder 7), below a standby's extra id (qos.hpp) and within
// one domain's ports (id <= 119: 7400 + 250 d + 11 + 2 id stays below the next domain's);
// nothing else has a fixed one.
TEST(Deployment, ParticipantIdsAreDistinctAndBelowTheExtraOnes) {
  for (int v : {1, 4, 16, 64}) {
    SCOPED_TRACE("V = " + std::to_string(v));
    const deploy::Deployment d(v);
    std::set<int> ids;
    for (const auto& i : d.instances(deploy::Role::loop)) {
      ASSERT_GE(i.participant_id, 0) << i.name;
      EXPECT_LE(i.participant_id, deploy::kMaxLoopParticipantId) << i.name;
      EXPECT_TRUE(ids.insert(i.participant_id).second) << i.name << ": participant id " << i.participant_id << " twice";
      EXPECT_EQ(d.participant_id("tsmpc-" + i.name), i.participant_id);
      EXPECT_EQ(tdds::qos::participant_id("tsmpc-" + i.name, v), i.participant_id);
      EXPECT_LE(10 + 2 * i.participant_id + 1, 249) << i.name << ": ports beyond its domain's";
    }
    EXPECT_EQ(ids.size(), static_cast<std::size_t>(v + 4));
    EXPECT_EQ(*d.participant_id("tsmpc-plant"), 0);
    EXPECT_EQ(*d.participant_id("tsmpc-estimator"), 1);
    EXPECT_EQ(*d.participant_id("tsmpc-mpc-worker-1"), 2);
    EXPECT_EQ(*d.participant_id("tsmpc-mpc-worker-" + std::to_string(v)), v + 1);
    EXPECT_EQ(*d.participant_id("tsmpc-blender"), v + 2);
    EXPECT_EQ(*d.participant_id("tsmpc-recorder"), v + 3);
    for (const std::string other : {"tsmpc-bridge", "tsmpcctl-12", "mpc-worker-1", "tsmpc-mpc-worker"})
      EXPECT_FALSE(d.participant_id(other)) << other;
    EXPECT_FALSE(d.participant_id("tsmpc-mpc-worker-" + std::to_string(v + 1)));
  }
  // An extra participant that knows V (a standby) takes an id above the deployment's.
  for (int v : {1, 4, 16, 36, 37, 64})
    for (int i = 0; i < 200; ++i) {
      const int id = tdds::qos::extra_participant_id(v);
      EXPECT_GT(id, v + 3) << "V = " << v;
      EXPECT_GE(id, 8) << "V = " << v;
      EXPECT_LE(id, v <= 36 ? 55 : 119) << "V = " << v;
    }
}

// deploy/compose.yaml runs exactly the table: by default one process per loop instance, the
// observer only in a profile, per-region extras only in a profile and one per region; the
// plant starts after every service whose READY it waits for; no command overrides a count the
// table derives; the environment it passes is what the services map to options. For every model:
// the file's per-region services are expanded for the model's V.
namespace {
void compose_runs_the_table(const launch::Project& p, const deploy::Deployment& d) {
  std::map<std::string, std::string> compose_of;  // default instance -> compose service
  std::map<std::string, std::multiset<std::string>> by_profile;
  for (const auto& s : p.services) {
    const std::string inst = instance_of(s);
    const auto i = d.instance(inst);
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
  EXPECT_EQ(defaults, names(d.instances(deploy::Role::loop)));
  for (const auto& [prof, insts] : by_profile)
    for (const auto& inst : insts) EXPECT_EQ(insts.count(inst), 1u) << "profile " << prof << " runs " << inst << " twice";
  for (const auto& o : d.instances(deploy::Role::observer))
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
  for (const auto& w : d.ready_wait_list("plant"))
    EXPECT_TRUE(before.count(compose_of[w])) << "the plant waits for " << w << " but may start before it";
}
}  // namespace

TEST(Deployment, ComposeFileRunsTheTable) {
  for (int v : {4, 16}) {
    SCOPED_TRACE("V = " + std::to_string(v));
    compose_runs_the_table(compose_file(v), deploy::Deployment(v));
  }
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
// reads (per-region writers in their region's partition, readers every region's), and nothing to
// anyone else: by default the 4 regions of the default model, with --regions V any V.
TEST(Deployment, SecurityGrantsAreTheTable) {
  ASSERT_EQ(std::system("command -v openssl >/dev/null"), 0) << "openssl is needed by init.sh";
  char tmpl[] = "/tmp/tsmpc-deploy-XXXXXX";
  ASSERT_TRUE(::mkdtemp(tmpl));
  for (const auto& [v, option] : std::vector<std::pair<int, std::string>>{{4, ""}, {16, " --regions 16"}}) {
    SCOPED_TRACE("V = " + std::to_string(v));
    const deploy::Deployment d(v);
    const fs::path dir = fs::path(tmpl) / ("material-" + std::to_string(v));
    const std::string cmd =
        "bash " + kSrc + "/deploy/security/init.sh " + dir.string() + " --days 2" + option + " >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::set<std::string> identities;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory() && e.path().filename() != "ca") identities.insert(e.path().filename().string());
    EXPECT_EQ(identities, names(d.all_instances())) << "init.sh's identities are not the table's instances";
    for (const auto& g : d.grants()) {
      SCOPED_TRACE(g.identity);
      const fs::path f = dir / g.identity / "permissions.xml";
      ASSERT_TRUE(fs::exists(f)) << f;
      const Permissions p = parse_permissions(read_file(f));
      EXPECT_EQ(p.publish, rules_of(g.publish)) << "publish rules of " << g.identity;
      EXPECT_EQ(p.subscribe, rules_of(g.subscribe)) << "subscribe rules of " << g.identity;
    }
  }
  // A count outside 1..64 is refused by name, before anything is made.
  const std::string bad = "bash " + kSrc + "/deploy/security/init.sh " + std::string(tmpl) + "/bad --regions 65 2>&1";
  FILE* f = ::popen(bad.c_str(), "r");
  ASSERT_TRUE(f);
  std::string out;
  for (char buf[256]; std::fgets(buf, sizeof buf, f);) out += buf;
  EXPECT_NE(::pclose(f), 0);
  EXPECT_NE(out.find("--regions 65"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(fs::path(tmpl) / "bad"));
  std::error_code ec;
  fs::remove_all(tmpl, ec);
}

// deploy/compose.yaml for a model of 16 vertices: 16 workers and 16 standbys, each told its region,
// its controller id and its own tuning (TSMPC_TUNING_OA<N>), the blender after every worker;
// the regions come from the model of TSMPC_SYSTEM. In a container the same command lines run.
TEST(Deployment, ComposeFileExpandsAWorkerAndAStandbyPerRegion) {
  std::string asked;
  const auto p = compose_file(16, {{"TSMPC_SYSTEM", "tests/models/x.yaml"}, {"TSMPC_TUNING_OA16", "/t/sixteen.yaml"},
                                   {"TSMPC_TUNING_OA3", "/t/three.yaml"}, {"TSMPC_TUNING_OA", "/t/none.yaml"}},
                              &asked);
  EXPECT_EQ(asked, "tests/models/x.yaml");
  EXPECT_EQ(p.regions, 16);
  const auto* blender = p.find("blender");
  ASSERT_TRUE(blender);
  std::set<std::string> blender_after;
  for (const auto& dep : blender->depends_on) blender_after.insert(dep.service);
  for (int r = 1; r <= 16; ++r) {
    for (const std::string role : {"primary", "standby"}) {
      const std::string name = "mpc-oa" + std::to_string(r) + (role == "standby" ? "-standby" : "");
      SCOPED_TRACE(name);
      const auto* s = p.find(name);
      ASSERT_TRUE(s);
      EXPECT_EQ(s->region, r);
      EXPECT_EQ(s->per_region_of, role == "standby" ? "mpc-oa-standby" : "mpc-oa");
      EXPECT_EQ(s->profiles, role == "standby" ? std::vector<std::string>{"standby"} : std::vector<std::string>{});
      const auto argv = s->argv();
      EXPECT_EQ(arg_after(argv, "--region"), std::to_string(r));
      EXPECT_EQ(arg_after(argv, "--controller-id"), "oa" + std::to_string(r) + "-" + role);
      EXPECT_EQ(arg_after(argv, "--strength"), role == "standby" ? "5" : "10");
      EXPECT_EQ(arg_after(argv, "--system"), "tests/models/x.yaml");
      EXPECT_EQ(arg_after(argv, "--tuning"), r == 16 ? "/t/sixteen.yaml" : r == 3 ? "/t/three.yaml" : "");
      EXPECT_EQ(blender_after.count(name), role == "primary" ? 1u : 0u);
      // The container of the instance runs the same command line.
      launch::ContainerRun run;
      run.engine = launch::Engine::Podman;
      run.name = "tsmpc-" + name + "-1-0";
      const auto c = launch::container_argv(*s, p, run);
      ASSERT_GE(c.size(), argv.size());
      EXPECT_TRUE(std::equal(argv.begin(), argv.end(), c.end() - static_cast<std::ptrdiff_t>(argv.size())));
      EXPECT_NE(std::find(c.begin(), c.end(), run.name), c.end());
    }
  }
  EXPECT_FALSE(p.find("mpc-oa17"));
  EXPECT_FALSE(p.find("mpc-oa"));
  EXPECT_EQ(blender_after, (std::set<std::string>{"recorder", "estimator", "mpc-oa1", "mpc-oa2", "mpc-oa3", "mpc-oa4",
                                                  "mpc-oa5", "mpc-oa6", "mpc-oa7", "mpc-oa8", "mpc-oa9", "mpc-oa10",
                                                  "mpc-oa11", "mpc-oa12", "mpc-oa13", "mpc-oa14", "mpc-oa15", "mpc-oa16"}));
}
