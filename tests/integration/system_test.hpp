#pragma once
// The base of the system-level test fixtures (System and Trust, Security, Multihost, Swap): a
// directory of the test's own and a DDS domain no other running test holds, the processes the
// test starts (terminated at the end, their logs printed when the test failed), and the removal
// of the shared-memory files they leave. The suites add only what is theirs (environment, network
// namespaces, security material, controller ids).
#include <cstdlib>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/config.hpp"
#include "deploy/deployment.hpp"
#include "process.hpp"
#include "proc/process.hpp"
#include "recording/run_db.hpp"

namespace tsmpc::test {

inline const std::string kBin = TSMPC_BIN_DIR;
inline const std::string kSrc = TSMPC_SOURCE_DIR;
inline const std::string kSystem = kSrc + "/deploy/config/paper-step.yaml";

// One process of a deployment: its name (also its log file's), its executable in kBin and the
// arguments of its role.
struct ServiceSpec {
  std::string name, exe;
  std::vector<std::string> args;
  int region = 0;  // 1..V for an mpc-worker
};

// The executable of a service named as the default deployment names them ("mpc-worker-3" runs
// tsmpc-mpc-worker).
inline std::string service_exe(const std::string& name) {
  const auto i = tsmpc::deploy::parse_instance(name);
  if (!i) throw std::invalid_argument("no service '" + name + "' in the deployment (deploy/deployment.hpp)");
  return i->service->executable;
}

// The deployment of the model of the system file `system`: its vertices are the regions.
inline tsmpc::deploy::Deployment deployment_of(const std::string& system) {
  return tsmpc::deploy::Deployment(tsmpc::control::load_system_config(system).model->nv());
}

// The processes of the deployment of `system`'s model (its loop services, deploy/deployment.hpp)
// in start order (the plant last), with their role arguments: every one --system (a worker also
// --region r, the recorder also --db), the plant followed by `plant_args`.
inline std::vector<ServiceSpec> deployment(const std::string& system, const std::string& db,
                                           const std::vector<std::string>& plant_args = {}) {
  std::vector<ServiceSpec> s;
  const auto dep = deployment_of(system);
  for (const auto& i : dep.instances(tsmpc::deploy::Role::loop)) {
    ServiceSpec spec{i.name, i.service->executable, {"--system", system}, i.region};
    if (i.name == "recorder") spec.args.insert(spec.args.end(), {"--db", db});
    if (i.region > 0) spec.args.insert(spec.args.end(), {"--region", std::to_string(i.region)});
    if (i.name == "plant") spec.args.insert(spec.args.end(), plant_args.begin(), plant_args.end());
    s.push_back(std::move(spec));
  }
  return s;
}

// The arguments every service of a run gets: its domain, the loop mode and period, and 60 s to
// find its peers.
inline std::vector<std::string> run_args(int domain, const std::string& mode, double period) {
  return {"--domain", std::to_string(domain), "--mode", mode, "--period", std::to_string(period),
          "--startup-timeout", "60"};
}

// What a suite's directory and domain are.
struct SystemTestOptions {
  std::string dir_prefix = "tsmpc-it";  // the test's directory: /tmp/<prefix>-XXXXXX
  // Claim a domain (domain_for, in domain_) and clean its port files at the end; a suite that
  // uses fixed domains says false, and then only `fastdds shm clean` runs at the end.
  bool own_domain = true;
  bool keep_dir_on_failure = false;  // for the logs and databases of a failed test
};

// The command line of `s`, with `extra` arguments after its own.
inline std::vector<std::string> command_of(const ServiceSpec& s, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> argv{kBin + "/" + s.exe};
  argv.insert(argv.end(), s.args.begin(), s.args.end());
  argv.insert(argv.end(), extra.begin(), extra.end());
  return argv;
}

class SystemTest : public ::testing::Test {
 public:
  using Env = std::map<std::string, std::string>;

 protected:
  explicit SystemTest(SystemTestOptions options = {}) : options_(std::move(options)) {}

  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    name_ = std::string(info->test_suite_name()) + "." + info->name();
    if (options_.own_domain) domain_ = domain_for(name_);
    dir_ = make_dir();
    ASSERT_FALSE(dir_.empty()) << "cannot make the test directory";
    db_ = dir_ + "/runs.db";
    prepared_ = true;
  }

  void TearDown() override {
    for (auto& p : procs_) p->terminate();
    if (HasFailure() || std::getenv("TSMPC_TEST_LOGS"))  // the services' logs: on failure, or asked for
      for (auto& p : procs_) std::cerr << "---- " << p->name() << " ----\n" << read_file(p->log_file());
    procs_.clear();
    if (!prepared_) return;
    after_processes();
    if (options_.own_domain) {
      clean_shm(domain_);
    } else {
      clean_shm();
    }
    std::error_code ec;
    if (!(options_.keep_dir_on_failure && HasFailure())) std::filesystem::remove_all(dir_, ec);
  }

  // The test's directory; "" if it cannot be made.
  virtual std::string make_dir() {
    std::string tmpl = "/tmp/" + options_.dir_prefix + "-XXXXXX";
    return ::mkdtemp(tmpl.data()) ? tmpl : std::string();
  }
  // Runs once every process the test started is gone, before the shared-memory files and the
  // directory are removed (not when SetUp did not get that far).
  virtual void after_processes() {}

  // Starts argv (its log: <dir>/<name>.log) with `env` added to this process's environment, in
  // `cwd` (empty: this process's working directory).
  Process& spawn(const std::string& name, const std::vector<std::string>& argv, const Env& env = {},
                 const std::string& cwd = {}) {
    // Set around the fork and restored after: Process passes this process's environment on.
    std::map<std::string, std::optional<std::string>> saved;
    for (const auto& [k, v] : env) {
      const char* old = ::getenv(k.c_str());
      saved[k] = old ? std::optional<std::string>(old) : std::nullopt;
      ::setenv(k.c_str(), v.c_str(), 1);
    }
    procs_.push_back(std::make_unique<Process>(name, argv, dir_ + "/" + name + ".log", cwd));
    for (const auto& [k, v] : saved) {
      if (v) {
        ::setenv(k.c_str(), v->c_str(), 1);
      } else {
        ::unsetenv(k.c_str());
      }
    }
    return *procs_.back();
  }
  // The service `s` with `extra` arguments after its own.
  Process& start_service(const ServiceSpec& s, const std::vector<std::string>& extra = {}, const Env& env = {}) {
    return spawn(s.name, command_of(s, extra), env);
  }

  Process& proc(const std::string& name) {
    for (auto& p : procs_)
      if (p->name() == name) return *p;
    throw std::runtime_error("no process " + name);
  }
  void expect_exit(const std::string& name, int code, std::chrono::milliseconds timeout) {
    auto rc = proc(name).wait(timeout);
    // The log of the process in question first: a long stack dump or the other logs may be cut.
    if (!rc || *rc != code) std::cout << "---- " << name << ".log ----\n" << tail(read_file(proc(name).log_file()), 6000);
    if (!rc) print_stacks(name);
    ASSERT_TRUE(rc.has_value()) << name << " did not exit";
    EXPECT_EQ(*rc, code) << name << " exit code";
  }
  static std::string tail(const std::string& s, std::size_t n) { return s.size() <= n ? s : "[...]" + s.substr(s.size() - n); }
  // A process that does not exit is evidence to keep: every thread's stack (gdb, when the
  // machine has it), printed before the fixture kills it.
  void print_stacks(const std::string& name) {
    const auto gdb = tsmpc::proc::find_in_path("gdb", ::getenv("PATH") ? ::getenv("PATH") : "");
    if (gdb.empty()) return;
    tsmpc::proc::Options o;
    o.argv = {gdb.string(), "-batch", "-p", std::to_string(proc(name).pid()), "-ex", "thread apply all bt"};
    o.out = tsmpc::proc::Stream::pipe();
    o.err = tsmpc::proc::Stream::to_stdout();
    const auto r = tsmpc::proc::run(o, std::chrono::seconds(60));
    std::cout << "---- " << name << " did not exit; its threads:\n" << r.out << "---- end of " << name << "\n";
  }
  void expect_clean_exit(const std::string& name, std::chrono::milliseconds timeout = std::chrono::seconds(90)) {
    expect_exit(name, 0, timeout);
  }

  std::string only_run(const recording::RunReader& r) {
    auto runs = r.runs();
    EXPECT_EQ(runs.size(), 1u);
    return runs.empty() ? std::string() : runs.front().run_id;
  }
  // The default scenario with another Ts (realtime needs --period == Ts): written to the test dir.
  std::string system_with_ts(const std::string& ts) { return test::system_with_ts(kSystem, ts, dir_); }

  std::string name_, dir_, db_;
  int domain_ = 0;
  std::vector<std::unique_ptr<Process>> procs_;

 private:
  SystemTestOptions options_;
  bool prepared_ = false;
};

}  // namespace tsmpc::test
