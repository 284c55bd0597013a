// tsmpc-launch: runs a Docker Compose file natively (no Docker), or each service in a container
// of its own through podman's or docker's CLI. See docs/launch.md.
//   tsmpc-launch up     [-f FILE] [--profile P ...] [--bin-dir DIR] [--project-name NAME]
//                       [--timeout S] [--exit-with SERVICE] [--[no-]clean-shm]
//                       [--engine native|podman|docker] [--image IMAGE]
//   tsmpc-launch ps     [-f FILE] [--project-name NAME]
//   tsmpc-launch config [-f FILE] [--profile P ...] [--services]
#include "compose.hpp"
#include "control/config.hpp"
#include "engine.hpp"
#include "supervisor.hpp"
#include "proc/exit_code.hpp"
#include "proc/process.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

namespace tl = tsmpc::launch;
using tsmpc::ExitCode;

namespace {

tl::Project load(const std::string& file, const std::vector<std::string>& profiles, bool containers) {
  tl::LoadOptions opt;
  opt.profiles = profiles;
  opt.containers = containers;
  opt.env = tl::current_environment();
  // The per-region services' count: the system file's model (relative to the working directory,
  // where the services resolve it too), checked as every service checks it.
  opt.regions_of = [](const std::string& system) { return tsmpc::control::load_system_config(system).model->nv(); };
  tl::Project p = tl::load_compose_file(file, opt);
  for (const auto& w : p.warnings) spdlog::warn("{}", w);
  for (const auto& i : p.infos) spdlog::info("{}", i);
  if (p.regions > 0) spdlog::info("{} regions (the model of {}): one instance of each per-region service per region", p.regions, p.regions_system);
  return p;
}

// --engine podman|docker: checks every service can run as a container before anything starts
// (ComposeError -> exit 2), creates missing bind-mount sources as Docker Compose does, and points
// podman at the compose directory's containers.conf when none is set. False: refused (logged).
bool prepare_engine(tl::Engine engine, const std::string& image, const tl::Project& project,
                    tl::UpOptions& opt) {
  const std::string program = tl::engine_program(engine);
  // The services' PATH (--bin-dir first), where the supervisor will look for the CLI.
  const char* env_path = std::getenv("PATH");
  const std::string path = opt.bin_dir.string() + ":" + (env_path ? env_path : "/usr/bin:/bin");
  if (tsmpc::proc::find_in_path(program, path).empty()) {
    spdlog::error("--engine {}: '{}' not found in {}", program, program, path);
    return false;
  }
  opt.engine = engine;
  opt.image = image;
  // What the launcher itself set for the services (natively they inherit its environment).
  opt.container_env = {{"TSMPC_DEPLOYMENT", std::getenv("TSMPC_DEPLOYMENT")}};
  for (const auto& s : project.services) {
    tl::ContainerRun probe;
    probe.engine = engine;
    probe.name = "probe";
    probe.image = image;
    (void)tl::container_argv(s, project, probe);  // throws what cannot be honoured
    for (const auto& b : tl::binds(s, project)) {
      if (std::filesystem::exists(b.source)) continue;
      std::filesystem::create_directories(b.source);
      spdlog::info("{}: created the volume's host directory {}", s.name, b.source);
    }
  }
  if (engine == tl::Engine::Podman) {
    const char* conf = std::getenv("CONTAINERS_CONF");
    const auto ours = project.dir / "podman" / "containers.conf";
    if ((conf == nullptr || *conf == '\0') && std::filesystem::exists(ours)) {
      ::setenv("CONTAINERS_CONF", ours.c_str(), 1);
      spdlog::info("CONTAINERS_CONF unset: using {}", ours.string());
    } else if (conf != nullptr && *conf != '\0') {
      spdlog::info("CONTAINERS_CONF={}", conf);
    }
  }
  spdlog::info("engine {}: each service in a container of its own (image {})", program,
               image.empty() ? std::string("from the file") : image);
  return true;
}

struct Cli {
  std::string file = "deploy/compose.yaml";
  std::vector<std::string> profiles;
  std::string project_name;
  std::string bin_dir = tsmpc::proc::self_dir().string();
  double timeout_s = -1;
  std::string exit_with;
  bool clean_shm = true;
  bool services_only = false;
  bool quiet = false;
  std::string engine_name = "native";
  std::string image;
  CLI::App* up = nullptr;
  CLI::App* ps = nullptr;
  CLI::App* config = nullptr;
};

void add_options(CLI::App& app, Cli& c) {
  c.up = app.add_subcommand("up", "start the services and supervise them until they end");
  c.ps = app.add_subcommand("ps", "list the services of a running `up`");
  c.config = app.add_subcommand("config", "print the resolved services in start order");
  for (auto* sub : {c.up, c.ps, c.config})
    sub->add_option("-f,--file", c.file, "compose file")->capture_default_str();
  for (auto* sub : {c.up, c.config})
    sub->add_option("--profile", c.profiles, "enable services of this profile (repeatable; * = all)");
  for (auto* sub : {c.up, c.ps})
    sub->add_option("-p,--project-name", c.project_name,
                    "project name (default: compose `name`, else the file's directory name)");
  c.up->add_option("--bin-dir", c.bin_dir, "directory prepended to PATH for the services")
      ->capture_default_str();
  c.up->add_option("--timeout", c.timeout_s,
                   "stop grace period in seconds for every service (overrides stop_grace_period)");
  c.up->add_option("--exit-with", c.exit_with,
                   "when SERVICE exits, stop the others and exit with its code "
                   "(overrides x-tsmpc-exit-with)");
  c.up->add_option("--engine", c.engine_name,
                   "native: the services as processes here; podman or docker: each service in a "
                   "container of its own (`<engine> run --rm`, supervised like a process)")
      ->capture_default_str();
  c.up->add_option("--image", c.image, "with --engine: run every service from IMAGE (e.g. tsmpc:<hash>) "
                                       "instead of the file's `image`");
  c.up->add_flag("--clean-shm,!--no-clean-shm", c.clean_shm,
                 "after shutdown remove unused Fast DDS shared-memory files (default on)");
  c.config->add_flag("--services", c.services_only, "print only the service names, in start order");
  app.add_flag("-q,--quiet", c.quiet, "only warnings and errors from the launcher itself");
}

// `up` of a loaded project: the supervisor's options from the command line, then run_up.
int up_project(const Cli& c, const tl::Project& project, tl::Engine engine, const tl::Env& env) {
  tl::UpOptions opt;
  opt.bin_dir = c.bin_dir;
  if (c.timeout_s >= 0) opt.timeout = std::chrono::milliseconds(static_cast<long long>(c.timeout_s * 1000 + 0.5));
  opt.exit_with = c.exit_with;
  if (!c.exit_with.empty() && project.find(c.exit_with) == nullptr) {
    spdlog::error("--exit-with names service '{}', which is not defined or not enabled", c.exit_with);
    return to_int(ExitCode::bad_input);
  }
  opt.project = tl::project_name(project, c.project_name, env);
  opt.state_file = tl::state_file_path(opt.project);
  opt.clean_shm = c.clean_shm;
  if (engine != tl::Engine::Native && !prepare_engine(engine, c.image, project, opt))
    return to_int(ExitCode::bad_input);
  if (!project.disabled.empty()) {
    std::string d;
    for (const auto& s : project.disabled) d += (d.empty() ? "" : ", ") + s;
    spdlog::info("not enabled by the selected profiles: {}", d);
  }
  spdlog::info("project '{}': {} service(s), state file {}", opt.project, project.services.size(),
               opt.state_file.string());
  return tl::run_up(project, opt);
}

}  // namespace

int main(int argc, char** argv) {
  auto logger = spdlog::stderr_color_st("tsmpc-launch");
  logger->set_pattern("%n %^%l%$: %v");
  spdlog::set_default_logger(logger);

  CLI::App app{"tsmpc-launch: runs a Docker Compose file natively, without Docker"};
  app.require_subcommand(1);
  Cli c;
  add_options(app, c);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));  // prints help or the error
  }
  if (c.quiet) spdlog::set_level(spdlog::level::warn);

  // One deployment token per `up` (admission.hpp): the services obey only writers that
  // announce it, so a second deployment on the same domain is never obeyed. A token already in
  // the environment is kept (a test or an operator joining on purpose).
  if (*c.up) {
    const char* d = std::getenv("TSMPC_DEPLOYMENT");
    if (!d || !*d) {
      const std::string token = "launch-" + std::to_string(::getpid()) + "-" +
                                std::to_string(std::chrono::system_clock::now().time_since_epoch().count());
      ::setenv("TSMPC_DEPLOYMENT", token.c_str(), 1);
    }
  }
  try {
    const auto env = tl::current_environment();
    if (*c.ps) {
      const auto name = tl::peek_project_name(c.file, c.project_name, env);
      return tl::run_ps(tl::state_file_path(name), stdout);
    }
    const tl::Engine engine = *c.up ? tl::parse_engine(c.engine_name) : tl::Engine::Native;
    if (engine == tl::Engine::Native && !c.image.empty()) {
      spdlog::error("--image '{}' needs --engine podman or docker", c.image);
      return to_int(ExitCode::bad_input);
    }
    const tl::Project project = load(c.file, c.profiles, engine != tl::Engine::Native);
    if (*c.config) {
      if (c.services_only) {
        for (const auto& s : project.services) std::cout << s.name << '\n';
      } else {
        std::cout << tl::to_yaml(project);
      }
      return to_int(ExitCode::ok);
    }
    return up_project(c, project, engine, env);
  } catch (const tl::ComposeError& e) {
    spdlog::error("{}", e.what());
    return to_int(ExitCode::bad_input);
  } catch (const std::exception& e) {  // reading the file and the environment (run_up returns its code)
    spdlog::error("{}", e.what());
    return to_int(ExitCode::bad_input);
  }
}
