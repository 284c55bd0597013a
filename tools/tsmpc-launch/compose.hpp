// Docker Compose file model and parser for tsmpc-launch (native runner, or a container engine's
// CLI: engine.hpp).
//
// Only the subset of the Compose specification that makes sense for native processes is
// implemented, plus the container keys the engine runner honours (image, network_mode, ipc,
// volumes); natively those are accepted and ignored (reported as info), every other key is
// reported as a warning. See docs/launch.md.
#pragma once

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tsmpc::launch {

// A malformed file, a cycle, an unknown dependency, a bad value: the launcher exits with 2.
struct ComposeError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class RestartPolicy { No, Always, OnFailure };
enum class DependCondition { Started, CompletedSuccessfully };

struct Dependency {
  std::string service;
  DependCondition condition = DependCondition::Started;
};

struct Service {
  std::string name;
  std::size_t file_index = 0;                // position in the file (tie-break of the order)
  std::vector<std::string> entrypoint;       // optional; argv = entrypoint + command
  std::vector<std::string> command;
  std::vector<std::pair<std::string, std::string>> environment;  // file order, interpolated
  std::vector<Dependency> depends_on;
  RestartPolicy restart = RestartPolicy::No;
  int max_restarts = -1;                     // on-failure:N; -1 = unlimited
  std::vector<std::string> profiles;
  std::filesystem::path working_dir;         // empty: the launcher's working directory
  int stop_signal = 15;                      // SIGTERM
  std::string stop_signal_name = "SIGTERM";
  std::chrono::milliseconds stop_grace_period{10000};
  // Container keys: used by `up --engine podman|docker` (engine.hpp), ignored natively.
  std::string image;
  std::string network_mode;                  // empty when not given
  std::string ipc;                           // empty when not given
  std::vector<std::string> volumes;          // short syntax as written (interpolated)
  std::string volume_error;                  // volumes the container runner cannot read (why)
  std::string container_working_dir;         // working_dir as written: a path in the container
  // An instance of a per-region service (x-tsmpc-per-region): the service as written, its region.
  std::string per_region_of;                 // empty for an ordinary service
  int region = 0;                            // 1..regions

  [[nodiscard]] std::vector<std::string> argv() const;
  [[nodiscard]] std::string restart_string() const;
};

struct Project {
  std::string name;                          // top-level `name` (may be empty)
  std::filesystem::path file;                // the compose file (empty when parsed from a string)
  std::filesystem::path dir;                 // its directory (relative paths resolve against it)
  std::vector<Service> services;             // enabled services, in start order
  std::vector<std::string> disabled;         // services left out by profile selection
  std::string exit_with;                     // x-tsmpc-exit-with (may be empty)
  std::string regions_system;                // x-tsmpc-regions.system: the system file whose model's vertices are the regions
  int regions = 0;                           // its model's vertices; 0 when no service is per-region
  std::vector<std::string> warnings;         // unknown keys, unset variables, ...
  std::vector<std::string> infos;            // container-only keys ignored natively, ...

  [[nodiscard]] const Service* find(std::string_view service) const;
};

using Env = std::map<std::string, std::string, std::less<>>;

struct LoadOptions {
  std::vector<std::string> profiles;         // selected profiles ("*" selects all)
  Env env;                                   // interpolation source (the launcher's environment)
  bool read_dotenv = true;                   // also read `.env` next to the compose file
  bool containers = false;                   // for a container engine: no "ignored natively" infos
  // The regions of a system file (x-tsmpc-regions.system, interpolated): its model's vertices.
  // Throws with a message naming the file. Needed only by a file with per-region services.
  std::function<int(const std::string& system)> regions_of;
};

// A per-region service (key x-tsmpc-per-region: {name: N, variables: {K: P, ...}}) is V services,
// V = options.regions_of(x-tsmpc-regions.system); instance r is parsed with TSMPC_REGION=r and,
// for each K: P, K = the value of the variable P<r> (unset when P<r> is), and is named N
// interpolated so. A depends_on naming the per-region service names every instance.

// The process environment as a map.
Env current_environment();

// Compose variable interpolation: $$, $VAR, ${VAR}, ${VAR:-def}, ${VAR-def}, ${VAR:?err},
// ${VAR?err}, ${VAR:+alt}, ${VAR+alt}; defaults may nest. An unset variable without a default
// becomes "" and adds a warning to `warnings` (when given). ${VAR?err} unset -> ComposeError.
std::string interpolate(std::string_view text, const Env& env,
                        std::vector<std::string>* warnings = nullptr);

// Shell-like word splitting: blanks separate words, '...' is literal, "..." honours \" \\ \$ \`,
// a backslash outside quotes escapes the next character. Unbalanced quotes -> ComposeError.
std::vector<std::string> split_command(std::string_view text);

// Compose durations: "10s", "500ms", "1m30s", "1h", "2.5s", "250us"; a bare number is seconds.
std::chrono::milliseconds parse_duration(std::string_view text);

// "SIGTERM", "TERM", "15" -> 15; unknown -> ComposeError.
int parse_signal(std::string_view text);
std::string signal_name(int sig);

Project load_compose_file(const std::filesystem::path& file, const LoadOptions& options);
Project load_compose_string(const std::string& yaml, const std::filesystem::path& dir,
                            const LoadOptions& options);

// --project-name, else COMPOSE_PROJECT_NAME, else `name`, else the file's directory name;
// normalised to [a-z0-9_-].
std::string project_name(const Project& project, std::string_view override_name,
                         const Env& env);

// Only the project name of a compose file, without full validation (for `ps`).
std::string peek_project_name(const std::filesystem::path& file, std::string_view override_name,
                              const Env& env);

// Resolved project as YAML (for `tsmpc-launch config`).
std::string to_yaml(const Project& project);

}  // namespace tsmpc::launch
