// tsmpc-launch: Compose parsing (order, interpolation, profiles, unknown keys, errors), the
// container engine's argv of a service, and end-to-end runs of the built launcher with /bin/sh
// services and a /bin/sh stand-in for the engine CLI (no DDS, no podman needed). Every wait is a
// bounded poll on an event (a file appears, the launcher exits), never a fixed sleep.
#include "compose.hpp"
#include "engine.hpp"
#include "supervisor.hpp"
#include "proc/process.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
namespace tl = tsmpc::launch;
namespace proc = tsmpc::proc;
using namespace std::chrono_literals;

namespace {

constexpr auto kTimeout = 30s;  // generous overall bound of every wait

std::string read_file(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void write_file(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string l; std::getline(ss, l);) out.push_back(l);
  return out;
}

bool wait_for(const std::function<bool()>& cond, std::chrono::milliseconds timeout = kTimeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (cond()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return cond();
}

bool pid_gone(pid_t pid) {
  if (::kill(pid, 0) < 0) return errno == ESRCH;
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(f, line)) return true;
  const auto rp = line.rfind(')');
  return rp != std::string::npos && rp + 2 < line.size() && line[rp + 2] == 'Z';
}

pid_t read_pid(const fs::path& p) {
  std::ifstream f(p);
  long v = 0;
  f >> v;
  return static_cast<pid_t>(v);
}

// A temporary directory; on destruction every pid written to a *.pid file in it is SIGKILLed
// (with its process group), so a failing test leaves nothing running.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "tsmpc-launch-test-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(path_, ec)) {
      if (e.path().extension() != ".pid") continue;
      const pid_t pid = read_pid(e.path());
      if (pid > 1) {
        ::kill(-pid, SIGKILL);
        ::kill(pid, SIGKILL);
      }
    }
    fs::remove_all(path_, ec);
  }
  [[nodiscard]] const fs::path& path() const { return path_; }
  [[nodiscard]] fs::path operator/(const std::string& name) const { return path_ / name; }
  // The project name derived from the directory: unique per test.
  [[nodiscard]] std::string project() const { return path_.filename().string(); }

 private:
  fs::path path_;
};

// The launcher run as a child process (own process group), output to DIR/out.log; killed with
// its group and reaped on destruction.
class Launcher {
 public:
  Launcher(const TempDir& dir, const std::vector<std::string>& args) : log_(dir / "out.log") {
    proc::Options o;
    o.argv = {TSMPC_LAUNCH_EXE};
    o.argv.insert(o.argv.end(), args.begin(), args.end());
    o.in = proc::Stream::inherit();
    o.out = proc::Stream::file(log_, /*append=*/true);
    o.err = proc::Stream::to_stdout();
    o.cwd = dir.path();
    o.group = proc::Group::own_group;
    child_ = proc::Child::spawn(o);
  }
  [[nodiscard]] pid_t pid() const { return child_.pid(); }
  void signal(int sig) { child_.signal(sig); }
  // Exit code (128+N when killed by signal N), or nullopt on timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout = kTimeout) {
    const auto e = child_.wait(timeout);
    return e ? std::optional<int>(e->code()) : std::nullopt;
  }
  [[nodiscard]] std::string output() const { return read_file(log_); }

 private:
  fs::path log_;
  proc::Child child_;
};

// Runs the launcher synchronously (for `config` / `ps`), returning exit code and output.
std::pair<int, std::string> run_launcher(const TempDir& dir, const std::vector<std::string>& args,
                                         const std::string& log_name) {
  const fs::path log = dir / log_name;
  proc::Options o;
  o.argv = {TSMPC_LAUNCH_EXE};
  o.argv.insert(o.argv.end(), args.begin(), args.end());
  o.in = proc::Stream::inherit();
  o.out = proc::Stream::file(log);
  o.err = proc::Stream::to_stdout();
  o.cwd = dir.path();
  return {proc::run(o).exit.code(), read_file(log)};
}

tl::Project parse(const std::string& yaml, std::vector<std::string> profiles = {},
                  tl::Env env = {}) {
  tl::LoadOptions opt;
  opt.profiles = std::move(profiles);
  opt.env = std::move(env);
  opt.read_dotenv = false;
  return tl::load_compose_string(yaml, "/tmp", opt);
}

std::vector<std::string> names(const tl::Project& p) {
  std::vector<std::string> out;
  for (const auto& s : p.services) out.push_back(s.name);
  return out;
}

bool contains(const std::vector<std::string>& v, const std::string& needle) {
  return std::any_of(v.begin(), v.end(),
                     [&](const std::string& s) { return s.find(needle) != std::string::npos; });
}

}  // namespace

// ---------------------------------------------------------------------------- parser

TEST(ComposeParse, StartOrderFollowsDependsOnWithTiesInFileOrder) {
  const auto p = parse(R"(
services:
  blender: {command: "true", depends_on: [mpc1, mpc2]}
  mpc2: {command: "true", depends_on: {estimator: {condition: service_started}}}
  mpc1: {command: "true", depends_on: [estimator]}
  recorder: {command: "true"}
  estimator: {command: "true", depends_on: [plant]}
  plant: {command: "true"}
)");
  EXPECT_EQ(names(p), (std::vector<std::string>{"recorder", "plant", "estimator", "mpc2", "mpc1",
                                                "blender"}));
}

TEST(ComposeParse, CommandFormsEntrypointAndQuotes) {
  const auto p = parse(R"(
services:
  a:
    command: sh -c 'echo "a b"; exit 0' "x y" z\ w
  b:
    entrypoint: [env]
    command: ["X=1", "printenv", "X"]
)");
  EXPECT_EQ(p.services[0].argv(), (std::vector<std::string>{"sh", "-c", "echo \"a b\"; exit 0", "x y", "z w"}));
  EXPECT_EQ(p.services[1].argv(), (std::vector<std::string>{"env", "X=1", "printenv", "X"}));
  EXPECT_THROW(tl::split_command("sh -c 'oops"), tl::ComposeError);
}

TEST(ComposeParse, InterpolationInEnvironmentAndCommand) {
  const tl::Env env = {{"DOMAIN", "42"}, {"EMPTY", ""}, {"BIN", "tsmpc-plant"}};
  const auto p = parse(R"(
services:
  plant:
    command: ${BIN} --domain ${DOMAIN} --cfg ${CFG:-deploy/config/paper-step.yaml} --cost $$5
    environment:
      ROS_DOMAIN: ${DOMAIN}
      A: ${EMPTY:-fallback}
      B: ${EMPTY-kept-empty}
      C: ${UNSET_VAR}
      D: ${DOMAIN:+set}
      E: ${NOPE:-${DOMAIN}}
      F: 3
  est:
    command: ["echo", "$DOMAIN"]
    environment: ["K=V=W", "DOMAIN"]
)", {}, env);
  const auto& plant = *p.find("plant");
  EXPECT_EQ(plant.argv(), (std::vector<std::string>{"tsmpc-plant", "--domain", "42", "--cfg",
                                                    "deploy/config/paper-step.yaml", "--cost", "$5"}));
  const std::vector<std::pair<std::string, std::string>> want = {
      {"ROS_DOMAIN", "42"}, {"A", "fallback"}, {"B", ""}, {"C", ""}, {"D", "set"}, {"E", "42"}, {"F", "3"}};
  EXPECT_EQ(plant.environment, want);
  EXPECT_TRUE(contains(p.warnings, "UNSET_VAR"));
  const auto& est = *p.find("est");
  EXPECT_EQ(est.argv(), (std::vector<std::string>{"echo", "42"}));
  const std::vector<std::pair<std::string, std::string>> want_est = {{"K", "V=W"}, {"DOMAIN", "42"}};
  EXPECT_EQ(est.environment, want_est);
  EXPECT_THROW(parse("services:\n  a: {command: \"echo ${MUST:?set it}\"}\n"), tl::ComposeError);
}

TEST(ComposeParse, ProfilesSelectServices) {
  const std::string yaml = R"(
services:
  plant: {command: "true"}
  standby: {command: "true", profiles: [standby]}
  debug: {command: "true", profiles: [debug, all]}
)";
  EXPECT_EQ(names(parse(yaml)), (std::vector<std::string>{"plant"}));
  EXPECT_EQ(parse(yaml).disabled, (std::vector<std::string>{"standby", "debug"}));
  EXPECT_EQ(names(parse(yaml, {"all"})), (std::vector<std::string>{"plant", "debug"}));
  EXPECT_EQ(names(parse(yaml, {"standby", "debug"})),
            (std::vector<std::string>{"plant", "standby", "debug"}));
  EXPECT_EQ(names(parse(yaml, {"*"})).size(), 3U);
  EXPECT_EQ(names(parse(yaml, {}, {{"COMPOSE_PROFILES", "standby"}})),
            (std::vector<std::string>{"plant", "standby"}));
  // An enabled service may not depend on a disabled one (unless required: false).
  EXPECT_THROW(parse("services:\n  a: {command: x, depends_on: [b]}\n  b: {command: x, profiles: [p]}\n"),
               tl::ComposeError);
  EXPECT_NO_THROW(parse("services:\n  a: {command: x, depends_on: {b: {required: false}}}\n"
                        "  b: {command: x, profiles: [p]}\n"));
  // A profile no service has (a typo) is refused, naming it and the file's profiles.
  for (const auto& [profiles, env, want] :
       std::vector<std::tuple<std::vector<std::string>, tl::Env, std::string>>{
           {{"standy"}, {}, "--profile standy: no service has this profile (profiles: all, debug, standby)"},
           {{}, {{"COMPOSE_PROFILES", "standby,vieww"}}, "COMPOSE_PROFILES vieww: no service has this profile"}}) {
    try {
      parse(yaml, profiles, env);
      ADD_FAILURE() << want;
    } catch (const tl::ComposeError& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  }
}

TEST(ComposeParse, UnknownKeysWarnContainerKeysInfo) {
  const auto p = parse(R"(
version: "3.9"
x-anything: {a: 1}
services:
  plant:
    command: "true"
    image: tsmpc:latest
    build: .
    network_mode: host
    ipc: host
    init: true
    volumes: [".:/src"]
    container_name: plant
    foo: bar
    x-note: fine
    restart: unless-stopped
    stop_signal: SIGINT
    stop_grace_period: 1m30s
)");
  EXPECT_TRUE(contains(p.warnings, "unknown key 'foo' in service 'plant' is not implemented by tsmpc-launch"));
  EXPECT_TRUE(contains(p.warnings, "unknown top-level key 'version'"));
  EXPECT_FALSE(contains(p.warnings, "x-"));
  EXPECT_EQ(p.infos.size(), 7U);
  EXPECT_TRUE(contains(p.infos, "'image'"));
  const auto& s = p.services[0];
  EXPECT_EQ(s.restart, tl::RestartPolicy::Always);
  EXPECT_EQ(s.stop_signal, SIGINT);
  EXPECT_EQ(s.stop_grace_period, 90s);
}

TEST(ComposeParse, RestartValues) {
  auto restart = [](const std::string& v) {
    return parse("services:\n  a: {command: x, restart: \"" + v + "\"}\n").services[0];
  };
  EXPECT_EQ(restart("no").restart, tl::RestartPolicy::No);
  EXPECT_EQ(restart("always").restart, tl::RestartPolicy::Always);
  EXPECT_EQ(restart("on-failure").max_restarts, -1);
  EXPECT_EQ(restart("on-failure:3").max_restarts, 3);
  EXPECT_EQ(restart("on-failure:3").restart, tl::RestartPolicy::OnFailure);
  EXPECT_THROW(restart("sometimes"), tl::ComposeError);
  EXPECT_THROW(restart("on-failure:x"), tl::ComposeError);
}

TEST(ComposeParse, ErrorsCycleUnknownDependencyMalformed) {
  try {
    parse("services:\n  a: {command: x, depends_on: [c]}\n  b: {command: x, depends_on: [a]}\n"
          "  c: {command: x, depends_on: [b]}\n  d: {command: x}\n");
    FAIL() << "cycle not detected";
  } catch (const tl::ComposeError& e) {
    EXPECT_NE(std::string(e.what()).find("dependency cycle"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("a -> c -> b -> a"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse("services:\n  a: {command: x, depends_on: [ghost]}\n"), tl::ComposeError);
  EXPECT_THROW(parse("services: [a, b]\n"), tl::ComposeError);
  EXPECT_THROW(parse("services:\n  a: {command: x\n"), tl::ComposeError);
  EXPECT_THROW(parse("services:\n  a: {restart: no}\n"), tl::ComposeError);  // no command
  EXPECT_THROW(parse("services:\n  a: {command: x, stop_grace_period: soon}\n"), tl::ComposeError);
  EXPECT_THROW(parse("services:\n  a: {command: x, stop_signal: SIGNOPE}\n"), tl::ComposeError);
  EXPECT_THROW(parse("x-tsmpc-exit-with: b\nservices:\n  a: {command: x}\n"), tl::ComposeError);
}

// A per-region service: one instance per region of x-tsmpc-regions.system's model, each with
// TSMPC_REGION and its region's variables; dependencies on it name every instance; a file the
// expansion cannot make sense of is refused by name.
TEST(ComposeParse, PerRegionServiceIsOneInstancePerRegion) {
  const std::string yaml =
      "x-tsmpc-regions: {system: \"${SYS:-default.yaml}\"}\n"
      "services:\n"
      "  w:\n"
      "    x-tsmpc-per-region: {name: \"w${TSMPC_REGION}\", variables: {T: TUNE_}}\n"
      "    command: run --region ${TSMPC_REGION:?per instance} ${T:+--tuning ${T}}\n"
      "  b: {command: x, depends_on: [w]}\n";
  const auto load = [&](tl::Env env, int regions, std::string* asked) {
    tl::LoadOptions opt;
    opt.env = std::move(env);
    opt.read_dotenv = false;
    opt.regions_of = [regions, asked](const std::string& system) {
      *asked = system;
      return regions;
    };
    return tl::load_compose_string(yaml, "/tmp", opt);
  };
  std::string asked;
  const auto p = load({{"SYS", "m.yaml"}, {"TUNE_2", "t2.yaml"}}, 3, &asked);
  EXPECT_EQ(asked, "m.yaml");
  EXPECT_EQ(p.regions, 3);
  EXPECT_EQ(names(p), (std::vector<std::string>{"w1", "w2", "w3", "b"}));
  EXPECT_EQ(p.find("w1")->argv(), (std::vector<std::string>{"run", "--region", "1"}));
  EXPECT_EQ(p.find("w2")->argv(), (std::vector<std::string>{"run", "--region", "2", "--tuning", "t2.yaml"}));
  EXPECT_EQ(p.find("w3")->region, 3);
  EXPECT_EQ(p.find("w3")->per_region_of, "w");
  ASSERT_EQ(p.find("b")->depends_on.size(), 3u);
  EXPECT_EQ(p.find("b")->depends_on[2].service, "w3");
  // Refused by name: a count outside 1..64, a model that cannot be read, no x-tsmpc-regions, one
  // name for every region.
  const auto refusal = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const tl::ComposeError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(refusal([&] { load({}, 65, &asked); }).find("65 regions, not 1..64"), std::string::npos);
  tl::LoadOptions bad;
  bad.read_dotenv = false;
  bad.regions_of = [](const std::string& system) -> int { throw std::runtime_error(system + ": no such file"); };
  EXPECT_NE(refusal([&] { tl::load_compose_string(yaml, "/tmp", bad); })
                .find("x-tsmpc-regions.system 'default.yaml': default.yaml: no such file"),
            std::string::npos);
  EXPECT_NE(refusal([&] { tl::load_compose_string(yaml.substr(yaml.find("services:")), "/tmp", bad); })
                .find("need the top-level key x-tsmpc-regions"),
            std::string::npos);
  std::string same = yaml;
  same.replace(same.find("w${TSMPC_REGION}"), 16, "w");
  bad.regions_of = [](const std::string&) { return 2; };
  EXPECT_NE(refusal([&] { tl::load_compose_string(same, "/tmp", bad); }).find("the same for two regions"),
            std::string::npos);
}

TEST(ComposeParse, DurationsSignalsAndMergeKeys) {
  EXPECT_EQ(tl::parse_duration("10s"), 10s);
  EXPECT_EQ(tl::parse_duration("500ms"), 500ms);
  EXPECT_EQ(tl::parse_duration("1m30s"), 90s);
  EXPECT_EQ(tl::parse_duration("2.5s"), 2500ms);
  EXPECT_EQ(tl::parse_duration("3"), 3s);
  EXPECT_EQ(tl::parse_signal("TERM"), SIGTERM);
  EXPECT_EQ(tl::parse_signal("sigint"), SIGINT);
  EXPECT_EQ(tl::parse_signal("9"), SIGKILL);
  const auto p = parse(R"(
x-dds: &dds
  environment: {TSMPC_DOMAIN: "7"}
  restart: on-failure
services:
  a:
    <<: *dds
    command: "true"
  b:
    <<: *dds
    restart: "no"
    command: "true"
)");
  EXPECT_EQ(p.services[0].environment.at(0).second, "7");
  EXPECT_EQ(p.services[0].restart, tl::RestartPolicy::OnFailure);
  EXPECT_EQ(p.services[1].restart, tl::RestartPolicy::No);
}

TEST(ComposeParse, ProjectName) {
  auto p = parse("name: My_Deploy\nservices:\n  a: {command: x}\n");
  EXPECT_EQ(tl::project_name(p, "", {}), "my_deploy");
  EXPECT_EQ(tl::project_name(p, "Other", {}), "other");
  p.name.clear();
  p.dir = "/somewhere/deploy";
  EXPECT_EQ(tl::project_name(p, "", {}), "deploy");
}

// ---------------------------------------------------------------------------- CLI

TEST(LaunchCli, ConfigPrintsStartOrderAndErrorsExitTwo) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  b: {command: "echo ${WHO:-world}", depends_on: [a], foo: 1}
  a: {command: "true"}
)");
  auto [rc, out] = run_launcher(dir, {"config", "-f", "compose.yaml", "--services"}, "config.log");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("a\nb\n"), std::string::npos) << out;
  EXPECT_NE(out.find("unknown key 'foo' in service 'b' is not implemented by tsmpc-launch"),
            std::string::npos) << out;
  std::tie(rc, out) = run_launcher(dir, {"config", "-f", "compose.yaml"}, "config2.log");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("echo, world"), std::string::npos) << out;

  write_file(dir / "cycle.yaml", "services:\n  a: {command: x, depends_on: [b]}\n  b: {command: x, depends_on: [a]}\n");
  std::tie(rc, out) = run_launcher(dir, {"up", "-f", "cycle.yaml"}, "cycle.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("dependency cycle"), std::string::npos) << out;
  write_file(dir / "bad.yaml", "services:\n  a: {command: x, restart: maybe}\n");
  std::tie(rc, out) = run_launcher(dir, {"config", "-f", "bad.yaml"}, "bad.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("bad restart value 'maybe'"), std::string::npos) << out;
  write_file(dir / "malformed.yaml", "services:\n  a: [\n");
  std::tie(rc, out) = run_launcher(dir, {"config", "-f", "malformed.yaml"}, "malformed.log");
  EXPECT_EQ(rc, 2) << out;
  std::tie(rc, out) = run_launcher(dir, {"config", "-f", "missing.yaml"}, "missing.log");
  EXPECT_EQ(rc, 2) << out;
}

// ---------------------------------------------------------------------------- up

TEST(LaunchUp, PrefixesEveryLineWithThePaddedServiceName) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  alpha:
    command: sh -c 'echo one; echo two >&2; printf "no-newline"'
  long-name:
    command: ["sh", "-c", "echo three; echo $$GREETING", "x"]
    environment: {GREETING: "hello ${NOBODY:-there}"}
    depends_on: [alpha]
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project()});  // default: --clean-shm
  ASSERT_EQ(l.wait(), 0) << l.output();
  const auto lines = lines_of(l.output());
  for (const char* want : {"alpha     | one", "alpha     | two", "alpha     | no-newline",
                           "long-name | three", "long-name | hello there"})
    EXPECT_TRUE(std::find(lines.begin(), lines.end(), want) != lines.end())
        << "missing line '" << want << "' in:\n" << l.output();
}

TEST(LaunchUp, OnFailureRestartsExactlyNTimesThenExitsNonZero) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  flaky:
    command: sh -c 'echo run >> runs.txt; exit 3'
    restart: on-failure:2
  steady:
    command: sh -c 'echo fine'
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  ASSERT_EQ(l.wait(), 1) << l.output();
  EXPECT_EQ(lines_of(read_file(dir / "runs.txt")).size(), 3U) << "1 run + 2 restarts";
  const auto out = l.output();
  EXPECT_NE(out.find("exited with code 3; restarting"), std::string::npos) << out;
  EXPECT_NE(out.find("restart 2/2"), std::string::npos) << out;
  EXPECT_EQ(out.find("restart 3/2"), std::string::npos) << out;
  EXPECT_NE(out.find("restart limit reached"), std::string::npos) << out;
}

// Exit code 2 is bad input: a restart would read the same input again, so the service is not
// restarted and the whole deployment stops, with one line naming the service and its error.
// The steady service would run for an hour; the launcher ends because it stops it.
TEST(LaunchUp, BadInputIsNotRestartedAndStopsTheDeploymentNamingTheCause) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  steady:
    command: sh -c 'echo up > up.txt; exec sleep 3600'
  refuses:
    command: ["sh", "-c", 'echo run >> runs.txt; printf "\033[31mrefuses: error: scenario.stpes: unknown key\033[0m\n" >&2; exit 2']
    restart: on-failure:3
    depends_on: [steady]
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  ASSERT_EQ(l.wait(), 2) << l.output();
  EXPECT_EQ(lines_of(read_file(dir / "runs.txt")).size(), 1U) << "never restarted";
  const auto out = l.output();
  EXPECT_NE(out.find("refuses: exited with code 2 (bad input; not restarted): refuses: error: scenario.stpes: unknown key\n"),
            std::string::npos)
      << out;
  EXPECT_EQ(out.find("restarting"), std::string::npos) << out;
  EXPECT_NE(out.find("stopping all services: 'refuses' refused its input"), std::string::npos) << out;
  EXPECT_NE(out.find("steady: killed by SIGTERM (code 143) (stopped)"), std::string::npos) << out;
  EXPECT_EQ(out.find("\033["), std::string::npos) << "the escapes reach a pipe";
}

TEST(LaunchUp, AlwaysRestartsUntilStopped) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  looper:
    command: sh -c 'echo run >> runs.txt; exit 0'
    restart: always
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  ASSERT_TRUE(wait_for([&] { return lines_of(read_file(dir / "runs.txt")).size() >= 3; }))
      << l.output();
  l.signal(SIGINT);
  EXPECT_EQ(l.wait(), 0) << l.output();
}

TEST(LaunchUp, SigtermStopsInReverseOrderAndLeavesNoProcess) {
  TempDir dir;
  // Each service: trap first, then publish its pid and its sleep's pid, then wait.
  auto svc = [](const std::string& n) {
    return "sh -c 'trap \"echo " + n + " >> order.txt; exit 0\" TERM; sleep 1000 & echo $$! > " + n +
           "-sleep.pid; echo $$$$ > " + n + ".tmp && mv " + n + ".tmp " + n + ".pid; wait'";
  };
  write_file(dir / "compose.yaml", "services:\n  c:\n    command: " + svc("c") +
                                       "\n    depends_on: [b]\n  a:\n    command: " + svc("a") +
                                       "\n  b:\n    command: " + svc("b") + "\n    depends_on: [a]\n");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  for (const char* n : {"a", "b", "c"})
    ASSERT_TRUE(wait_for([&] { return fs::exists(dir / (std::string(n) + ".pid")); }))
        << n << " did not start:\n" << l.output();

  // `ps` sees the three services running.
  auto [rc, ps] = run_launcher(dir, {"ps", "-f", "compose.yaml", "-p", dir.project()}, "ps.log");
  EXPECT_EQ(rc, 0) << ps;
  for (const char* n : {"a", "b", "c"}) {
    const std::string pid = std::to_string(read_pid(dir / (std::string(n) + ".pid")));
    EXPECT_NE(ps.find(pid), std::string::npos) << ps;
  }
  EXPECT_EQ(std::count(ps.begin(), ps.end(), '\n') >= 4, true) << ps;
  EXPECT_NE(ps.find("running"), std::string::npos) << ps;

  l.signal(SIGTERM);
  ASSERT_EQ(l.wait(), 0) << l.output();
  EXPECT_EQ(read_file(dir / "order.txt"), "c\nb\na\n") << l.output();
  for (const char* n : {"a", "b", "c", "a-sleep", "b-sleep", "c-sleep"}) {
    const pid_t pid = read_pid(dir / (std::string(n) + ".pid"));
    EXPECT_TRUE(wait_for([&] { return pid_gone(pid); }, 5s)) << n << " pid " << pid << " still alive";
  }
  EXPECT_FALSE(fs::exists(tl::state_file_path(dir.project())));
}

TEST(LaunchUp, ChildIgnoringSigtermIsKilledAfterGracePeriod) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  stubborn:
    command: sh -c 'trap "" TERM; echo $$$$ > s.tmp && mv s.tmp s.pid; while true; do sleep 0.05; done'
    stop_grace_period: 300ms
  polite:
    command: sh -c 'echo $$$$ > p.tmp && mv p.tmp p.pid; exec sleep 1000'
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  ASSERT_TRUE(wait_for([&] { return fs::exists(dir / "s.pid") && fs::exists(dir / "p.pid"); }))
      << l.output();
  const auto t0 = std::chrono::steady_clock::now();
  l.signal(SIGTERM);
  ASSERT_EQ(l.wait(), 0) << l.output();
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 300ms);
  const auto out = l.output();
  EXPECT_NE(out.find("stubborn: did not stop within 300 ms; sending SIGKILL"), std::string::npos) << out;
  EXPECT_TRUE(wait_for([&] { return pid_gone(read_pid(dir / "s.pid")); }, 5s));
  EXPECT_TRUE(wait_for([&] { return pid_gone(read_pid(dir / "p.pid")); }, 5s));
}

TEST(LaunchUp, TimeoutOptionOverridesGracePeriod) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  stubborn:
    command: sh -c 'trap "" TERM; echo $$$$ > s.tmp && mv s.tmp s.pid; while true; do sleep 0.05; done'
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm", "--timeout", "0.2"});
  ASSERT_TRUE(wait_for([&] { return fs::exists(dir / "s.pid"); })) << l.output();
  l.signal(SIGINT);
  ASSERT_EQ(l.wait(8s), 0) << l.output();  // far below the default 10 s grace
  EXPECT_NE(l.output().find("did not stop within 200 ms"), std::string::npos) << l.output();
  EXPECT_TRUE(wait_for([&] { return pid_gone(read_pid(dir / "s.pid")); }, 5s));
}

TEST(LaunchUp, ExitWithBringsEverythingDownWithItsCode) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
x-tsmpc-exit-with: plant
services:
  recorder:
    command: sh -c 'trap "echo recorder-stopped >> events.txt; exit 0" TERM; echo $$$$ > r.tmp && mv r.tmp r.pid; sleep 1000 & wait'
  plant:
    command: sh -c 'while [ ! -f r.pid ]; do sleep 0.02; done; echo scenario done; exit 5'
    depends_on: [recorder]
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  ASSERT_EQ(l.wait(), 5) << l.output();
  EXPECT_EQ(read_file(dir / "events.txt"), "recorder-stopped\n") << l.output();
  EXPECT_TRUE(wait_for([&] { return pid_gone(read_pid(dir / "r.pid")); }, 5s));
  EXPECT_NE(l.output().find("plant    | scenario done"), std::string::npos) << l.output();
}

TEST(LaunchUp, ExitWithOptionAndSuccessfulRun) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  worker:
    command: sh -c 'echo $$$$ > w.tmp && mv w.tmp w.pid; exec sleep 1000'
  plant:
    command: sh -c 'while [ ! -f w.pid ]; do sleep 0.02; done; exit 0'
)");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm",
                   "--exit-with", "plant"});
  ASSERT_EQ(l.wait(), 0) << l.output();
  EXPECT_TRUE(wait_for([&] { return pid_gone(read_pid(dir / "w.pid")); }, 5s));
}

TEST(LaunchUp, CompletedSuccessfullyGatesTheDependent) {
  TempDir dir;
  write_file(dir / "compose.yaml", R"(
services:
  main:
    command: sh -c 'echo main >> order.txt'
    depends_on:
      init: {condition: service_completed_successfully}
  init:
    command: sh -c 'while [ ! -f go ]; do sleep 0.02; done; echo init >> order.txt'
  broken-init:
    command: sh -c 'exit 4'
    profiles: [broken]
  never:
    command: sh -c 'echo never >> order.txt'
    profiles: [broken]
    depends_on:
      broken-init: {condition: service_completed_successfully}
)");
  {
    Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
    EXPECT_FALSE(l.wait(300ms).has_value());  // init waits for `go`; main must not run yet
    EXPECT_FALSE(fs::exists(dir / "order.txt"));
    write_file(dir / "go", "");
    ASSERT_EQ(l.wait(), 0) << l.output();
    EXPECT_EQ(read_file(dir / "order.txt"), "init\nmain\n");
  }
  fs::remove(dir / "order.txt");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm",
                   "--profile", "broken"});
  ASSERT_EQ(l.wait(), 1) << l.output();
  EXPECT_EQ(lines_of(read_file(dir / "order.txt")),
            (std::vector<std::string>{"init", "main"}));  // `never` did not run
  EXPECT_NE(l.output().find("never: not started"), std::string::npos) << l.output();
}

TEST(LaunchUp, MissingExecutableFailsTheService) {
  TempDir dir;
  write_file(dir / "compose.yaml", "services:\n  ghost:\n    command: no-such-program-tsmpc --x\n");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm"});
  ASSERT_EQ(l.wait(), 1) << l.output();
  EXPECT_NE(l.output().find("executable 'no-such-program-tsmpc' not found"), std::string::npos)
      << l.output();
}

TEST(LaunchUp, BinDirIsSearchedFirst) {
  TempDir dir;
  fs::create_directories(dir / "bin");
  write_file(dir / "bin" / "tsmpc-fake", "#!/bin/sh\necho fake \"$@\"\n");
  fs::permissions(dir / "bin" / "tsmpc-fake", fs::perms::owner_all);
  write_file(dir / "compose.yaml", "services:\n  fake:\n    command: tsmpc-fake --domain 3\n");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project(), "--no-clean-shm",
                   "--bin-dir", (dir / "bin").string()});
  ASSERT_EQ(l.wait(), 0) << l.output();
  EXPECT_NE(l.output().find("fake | fake --domain 3"), std::string::npos) << l.output();
}

// ---------------------------------------------------------------------------- container engines

namespace {

// A service as deploy/compose.yaml writes them (host network and IPC, a volume relative to the
// file), in a file at /srv/tsmpc/deploy.
const char* kContainerYaml = R"(
name: tsmpc
x-base: &base
  image: tsmpc:latest
  build: {context: .., dockerfile: deploy/Dockerfile}
  network_mode: host
  ipc: host
  environment:
    TSMPC_DEPLOYMENT: ${TSMPC_DEPLOYMENT:-}
    EMPTY: ""
  stop_signal: SIGINT
  stop_grace_period: 2500ms
services:
  recorder:
    <<: *base
    command: tsmpc-recorder --domain 7 --db runs/x.db
    volumes: ["../runs:/opt/tsmpc/runs", "/etc/tsmpc:/etc/tsmpc:ro", "~/sec:/sec"]
  tool:
    <<: *base
    entrypoint: [tsmpcctl, --verbose]
    command: ["swap", "--region", "2"]
    working_dir: /opt/tsmpc/deploy
)";

tl::Project container_project(tl::Env env = {}) {
  tl::LoadOptions opt;
  opt.env = std::move(env);
  opt.read_dotenv = false;
  opt.containers = true;
  return tl::load_compose_string(kContainerYaml, "/srv/tsmpc/deploy", opt);
}

tl::Project one_service(const std::string& keys) {
  tl::LoadOptions opt;
  opt.read_dotenv = false;
  opt.containers = true;
  return tl::load_compose_string("services:\n  s:\n    command: x\n" + keys, "/srv", opt);
}

std::string refusal(const tl::Project& p, tl::Engine engine = tl::Engine::Podman) {
  tl::ContainerRun run;
  run.engine = engine;
  run.name = "n";
  try {
    (void)tl::container_argv(p.services.front(), p, run);
  } catch (const tl::ComposeError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ContainerArgv, ServiceBecomesForegroundRunWithTheFilesKeys) {
  ::setenv("HOME", "/home/op", 1);
  const auto p = container_project({{"TSMPC_DEPLOYMENT", "dep-1"}});
  tl::ContainerRun run;
  run.engine = tl::Engine::Podman;
  run.name = "tsmpc-recorder-42-0";
  run.labels = {"io.tsmpc.launch.project=tsmpc"};
  run.env = {{"TSMPC_DEPLOYMENT", "from-launcher"}, {"EXTRA", "1"}};
  const std::vector<std::string> expected = {
      "podman", "run", "--rm", "--name", "tsmpc-recorder-42-0", "--label", "io.tsmpc.launch.project=tsmpc",
      "--network", "host", "--ipc", "host", "--stop-signal", "SIGINT", "--stop-timeout", "3",
      "--sig-proxy=true", "-v", "/srv/tsmpc/runs:/opt/tsmpc/runs", "-v", "/etc/tsmpc:/etc/tsmpc:ro",
      "-v", "/home/op/sec:/sec", "-e", "TSMPC_DEPLOYMENT=dep-1", "-e", "EMPTY=", "-e", "EXTRA=1",
      "tsmpc:latest", "tsmpc-recorder", "--domain", "7", "--db", "runs/x.db"};
  EXPECT_EQ(tl::container_argv(*p.find("recorder"), p, run), expected);
  // Docker: the same flags; --image replaces the file's image.
  run.engine = tl::Engine::Docker;
  run.image = "tsmpc:0123abcd";
  auto d = tl::container_argv(*p.find("recorder"), p, run);
  auto e = expected;
  e.front() = "docker";
  *std::find(e.begin(), e.end(), "tsmpc:latest") = "tsmpc:0123abcd";
  EXPECT_EQ(d, e);
}

TEST(ContainerArgv, EntrypointFirstWordIsTheFlagTheRestFollowsTheImage) {
  const auto p = container_project();
  tl::ContainerRun run;
  run.name = "t";
  const auto a = tl::container_argv(*p.find("tool"), p, run);
  const std::vector<std::string> tail = {"-w", "/opt/tsmpc/deploy", "-e", "TSMPC_DEPLOYMENT=", "-e", "EMPTY=",
                                         "--entrypoint", "tsmpcctl", "tsmpc:latest", "--verbose",
                                         "swap", "--region", "2"};
  ASSERT_GE(a.size(), tail.size());
  EXPECT_EQ(std::vector<std::string>(a.end() - static_cast<std::ptrdiff_t>(tail.size()), a.end()), tail);
}

TEST(ContainerArgv, WhatCannotBeHonouredIsRefusedByName) {
  EXPECT_NE(refusal(one_service("    image: i\n")).find("service 's': no network_mode"), std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: service:db\n"))
                .find("network_mode 'service:db' cannot be honoured by the podman engine"),
            std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: host\n    ipc: container:x\n"),
                    tl::Engine::Docker)
                .find("ipc 'container:x' cannot be honoured by the docker engine"),
            std::string::npos);
  EXPECT_NE(refusal(one_service("    network_mode: host\n")).find("no 'image'"), std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: host\n    volumes: [\"data:/d\"]\n"))
                .find("volume 'data:/d': named volumes are not implemented"),
            std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: host\n    volumes: [\"/d\"]\n"))
                .find("volume '/d': expected HOST:CONTAINER"),
            std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: host\n    volumes: [\"./d:rel\"]\n"))
                .find("the container path must be absolute"),
            std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: host\n"
                                "    volumes: [{type: bind, source: /a, target: /b}]\n"))
                .find("only the short syntax"),
            std::string::npos);
  EXPECT_NE(refusal(one_service("    image: i\n    network_mode: host\n    working_dir: rel\n"))
                .find("working_dir 'rel' must be absolute inside a container"),
            std::string::npos);
  EXPECT_EQ(refusal(one_service("    image: i\n    network_mode: none\n    ipc: private\n")), "");
  EXPECT_THROW((void)tl::parse_engine("kubernetes"), tl::ComposeError);
  EXPECT_EQ(tl::parse_engine("docker"), tl::Engine::Docker);
}

TEST(ContainerArgv, StartEventsOfTheProjectFromAGivenTime) {
  EXPECT_EQ(tl::start_events_argv(tl::Engine::Podman, "p", 1700000000),
            (std::vector<std::string>{"podman", "events", "--since", "1700000000", "--filter",
                                      "label=io.tsmpc.launch.project=p", "--filter", "event=start", "--format",
                                      "{{.Name}}"}));
  EXPECT_EQ(tl::start_events_argv(tl::Engine::Docker, "p", 5).back(), "{{.Actor.Attributes.name}}");
}

TEST(ContainerArgv, RemoveByNameWithoutWaiting) {
  EXPECT_EQ(tl::remove_argv(tl::Engine::Podman, {"a", "b"}),
            (std::vector<std::string>{"podman", "rm", "-f", "-t", "0", "-i", "a", "b"}));
  EXPECT_EQ(tl::remove_argv(tl::Engine::Docker, {"a"}), (std::vector<std::string>{"docker", "rm", "-f", "a"}));
}

TEST(ContainerArgv, NativeInfosNameContainerKeysEngineInfosOnlyTheUnused) {
  tl::LoadOptions opt;
  opt.read_dotenv = false;
  const auto native = tl::load_compose_string(kContainerYaml, "/srv/tsmpc/deploy", opt);
  EXPECT_TRUE(contains(native.infos, "key 'volumes' applies to containers only; ignored natively"));
  const auto engine = container_project();
  EXPECT_FALSE(contains(engine.infos, "'volumes'"));
  EXPECT_TRUE(contains(engine.infos, "key 'build' is not used by the container runner"));
}

// The supervisor drives the engine CLI: a stand-in `podman` (on --bin-dir) logs its argv and
// fails its first run, so the restart policy starts a second container under a new name; on the
// way out the launcher removes every container it started, by name.
TEST(LaunchUp, EngineRunsTheCliPerServiceAndRemovesItsContainersOnTheWayOut) {
  TempDir dir;
  fs::create_directories(dir / "bin");
  write_file(dir / "bin" / "podman",
             "#!/bin/sh\necho \"$*\" >> " + (dir / "calls.log").string() +
                 "\n[ \"$1\" = run ] || exit 0\necho \"in container: CONTAINERS_CONF=$CONTAINERS_CONF\"\n"
                 "[ -f " + (dir / "failed").string() + " ] && exit 0\ntouch " + (dir / "failed").string() +
                 "\nexit 3\n");
  fs::permissions(dir / "bin" / "podman", fs::perms::owner_all);
  fs::create_directories(dir / "podman");
  write_file(dir / "podman" / "containers.conf", "[engine]\n");
  write_file(dir / "compose.yaml",
             "services:\n  svc:\n    image: img:1\n    network_mode: host\n    restart: on-failure:1\n"
             "    command: tsmpc-x --a\n    volumes: [\"./out:/out\"]\n");
  ::unsetenv("CONTAINERS_CONF");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", "eng", "--no-clean-shm", "--engine", "podman",
                   "--image", "img:2", "--bin-dir", (dir / "bin").string()});
  ASSERT_EQ(l.wait(), 0) << l.output();
  // Its event stream (`events`, which ends at once here: signals then go to the CLI directly)
  // runs beside the CLIs, so its line may come anywhere.
  std::vector<std::string> calls;
  int events = 0;
  for (const auto& c : lines_of(read_file(dir / "calls.log"))) {
    if (c.rfind("events ", 0) == 0) ++events;
    else calls.push_back(c);
  }
  EXPECT_EQ(events, 1);
  const std::string pid = std::to_string(l.pid());
  ASSERT_EQ(calls.size(), 3u) << read_file(dir / "calls.log");
  EXPECT_EQ(calls[0].rfind("run --rm --name eng-svc-" + pid + "-0 --label io.tsmpc.launch.project=eng "
                           "--network host --stop-signal SIGTERM --stop-timeout 10 --sig-proxy=true -v " +
                               (dir / "out").string() + ":/out -e TSMPC_DEPLOYMENT=launch-",
                           0),
            0u)
      << calls[0];
  EXPECT_NE(calls[0].find(" img:2 tsmpc-x --a"), std::string::npos) << calls[0];
  EXPECT_EQ(calls[1].rfind("run --rm --name eng-svc-" + pid + "-1 ", 0), 0u) << calls[1];
  EXPECT_EQ(calls[2], "rm -f -t 0 -i eng-svc-" + pid + "-0 eng-svc-" + pid + "-1");
  EXPECT_TRUE(fs::is_directory(dir / "out")) << "the volume's host directory is made, as compose does";
  EXPECT_NE(l.output().find("in container: CONTAINERS_CONF=" + (dir / "podman" / "containers.conf").string()),
            std::string::npos)
      << l.output();
}

// The engines forward a signal only to a running container: a stop that comes before the
// container's start event is held until the event, then sent. The stand-in's `events` prints
// what the test writes into a FIFO, so the start event comes exactly when the test says.
TEST(LaunchUp, EngineHoldsTheStopSignalUntilTheContainerStartEvent) {
  TempDir dir;
  fs::create_directories(dir / "bin");
  const std::string fifo = (dir / "events.fifo").string(), term = (dir / "term").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  write_file(dir / "bin" / "podman",
             "#!/bin/sh\ncase \"$1\" in\n  events) echo \"$*\" > " + (dir / "events.args").string() +
                 "; exec cat " + fifo + " ;;\n  run) trap 'echo TERM > " + term +
                 "; exit 0' TERM; echo started; while :; do sleep 1 & wait $!; done ;;\nesac\nexit 0\n");
  fs::permissions(dir / "bin" / "podman", fs::perms::owner_all);
  write_file(dir / "compose.yaml", "services:\n  svc:\n    image: i\n    network_mode: host\n    command: x\n");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", "hold", "--no-clean-shm", "--engine", "podman",
                   "--bin-dir", (dir / "bin").string()});
  proc::Fd writer;
  ASSERT_TRUE(wait_for([&] {  // the launcher's event stream has opened the FIFO
    writer = proc::Fd(::open(fifo.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC));
    return static_cast<bool>(writer);
  })) << l.output();
  ASSERT_TRUE(wait_for([&] { return l.output().find("svc | started") != std::string::npos; })) << l.output();
  l.signal(SIGTERM);
  ASSERT_TRUE(wait_for([&] {
    return l.output().find("svc: stopping (SIGTERM once its container runs") != std::string::npos;
  })) << l.output();
  EXPECT_FALSE(fs::exists(term)) << "the stop signal went out before the container's start event";
  const std::string event = "hold-svc-" + std::to_string(l.pid()) + "-0\n";
  ASSERT_EQ(::write(writer.get(), event.data(), event.size()), static_cast<ssize_t>(event.size()));
  ASSERT_EQ(l.wait(), 0) << l.output();
  EXPECT_EQ(read_file(term), "TERM\n") << l.output();
  EXPECT_NE(l.output().find("svc: container running; sending SIGTERM"), std::string::npos) << l.output();
  EXPECT_EQ(read_file(dir / "events.args").rfind("events --since ", 0), 0u);
}

TEST(LaunchUp, EngineRefusesAFileItCannotHonourBeforeStartingAnything) {
  TempDir dir;
  fs::create_directories(dir / "bin");
  write_file(dir / "bin" / "docker", "#!/bin/sh\ntouch " + (dir / "ran").string() + "\n");
  fs::permissions(dir / "bin" / "docker", fs::perms::owner_all);
  write_file(dir / "compose.yaml", "services:\n  a:\n    image: i\n    network_mode: host\n    command: x\n"
                                   "  b:\n    image: i\n    network_mode: service:a\n    command: x\n");
  auto [rc, out] = run_launcher(dir, {"up", "-f", "compose.yaml", "-p", "refuse", "--engine", "docker",
                                      "--bin-dir", (dir / "bin").string()},
                                "up.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("service 'b': network_mode 'service:a' cannot be honoured by the docker engine"),
            std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(dir / "ran"));
  std::tie(rc, out) = run_launcher(dir, {"up", "-f", "compose.yaml", "--image", "i"}, "native.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--image 'i' needs --engine podman or docker"), std::string::npos) << out;
}

// ---------------------------------------------------------------------------- shm cleanup

TEST(LaunchShm, RemovesOnlyUnusedRecentFastDdsFiles) {
  TempDir dir;
  const auto since = std::chrono::system_clock::now() - 2s;
  write_file(dir / "fastrtps_0123456789abcdef", "segment");
  write_file(dir / "fastrtps_0123456789abcdef_el", "lock");
  write_file(dir / "fastrtps_held", "in use");
  write_file(dir / "unrelated_file", "keep");
  proc::Fd held(::open((dir / "fastrtps_held").c_str(), O_RDONLY | O_CLOEXEC));
  ASSERT_TRUE(held);
  EXPECT_EQ(tl::clean_shm(since, dir.path()), 2);
  EXPECT_FALSE(fs::exists(dir / "fastrtps_0123456789abcdef"));
  EXPECT_FALSE(fs::exists(dir / "fastrtps_0123456789abcdef_el"));
  EXPECT_TRUE(fs::exists(dir / "fastrtps_held"));
  EXPECT_TRUE(fs::exists(dir / "unrelated_file"));
  // Files older than the launcher are not its children's.
  held.reset();
  EXPECT_EQ(tl::clean_shm(std::chrono::system_clock::now() + 5s, dir.path()), 0);
  EXPECT_TRUE(fs::exists(dir / "fastrtps_held"));
}

TEST(LaunchShm, UpRemovesSegmentsLeftByItsServicesButNotHeldOnes) {
  TempDir dir;
  const std::string tag = dir.project().substr(dir.project().size() - 6);
  const fs::path left = "/dev/shm/fastrtps_tsmpclaunchtest_" + tag;
  const fs::path left_el = left.string() + "_el";
  const fs::path held = "/dev/shm/fastrtps_tsmpclaunchheld_" + tag;
  write_file(dir / "compose.yaml", "services:\n  dds:\n    command: sh -c 'echo seg > " +
                                       left.string() + "; echo lock > " + left_el.string() +
                                       "; echo $$$$ > d.tmp && mv d.tmp d.pid; exec sleep 1000'\n");
  Launcher l(dir, {"up", "-f", "compose.yaml", "-p", dir.project()});
  ASSERT_TRUE(wait_for([&] { return fs::exists(dir / "d.pid"); })) << l.output();
  write_file(held, "held by the test");
  proc::Fd fd(::open(held.c_str(), O_RDONLY | O_CLOEXEC));
  ASSERT_TRUE(fd);
  EXPECT_TRUE(fs::exists(left));
  l.signal(SIGTERM);
  ASSERT_EQ(l.wait(), 0) << l.output();
  EXPECT_FALSE(fs::exists(left)) << l.output();
  EXPECT_FALSE(fs::exists(left_el)) << l.output();
  EXPECT_TRUE(fs::exists(held)) << "a file open by a living process must stay";
  EXPECT_TRUE(pid_gone(read_pid(dir / "d.pid")));
  std::error_code ec;
  fs::remove(held, ec);
  fs::remove(left, ec);
  fs::remove(left_el, ec);
}
