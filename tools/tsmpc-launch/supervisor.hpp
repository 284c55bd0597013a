// Supervisor for a parsed compose Project: starts services (native processes, or a container
// engine's CLI per service) in dependency order, prefixes their output, applies restart
// policies, stops everything in reverse order on SIGINT/SIGTERM.
#pragma once

#include "compose.hpp"
#include "engine.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tsmpc::launch {

struct UpOptions {
  std::filesystem::path bin_dir;                  // prepended to PATH for the children
  std::optional<std::chrono::milliseconds> timeout;  // overrides every stop_grace_period
  std::string exit_with;                          // overrides x-tsmpc-exit-with when set
  std::string project;                            // project name (state file)
  std::filesystem::path state_file;               // empty: no state file
  bool clean_shm = true;
  std::FILE* out = stdout;                        // prefixed service output
  // Not Native: every service is `<engine> run` in the foreground (engine.hpp container_argv),
  // named <project>-<service>-<launcher pid>-<start>, with `image` overriding the file's (when
  // set) and `container_env` given to each; on the way out `<engine> rm -f` by name.
  Engine engine = Engine::Native;
  std::string image;
  std::vector<std::pair<std::string, std::string>> container_env;
};

// Runs the project until every service has exited, or until SIGINT/SIGTERM/SIGHUP (or the
// exit-with service exiting) brings it down. Returns the launcher's exit code.
int run_up(const Project& project, const UpOptions& options);

// `ps`: prints the table of the state file; returns the exit code.
int run_ps(const std::filesystem::path& state_file, std::FILE* out);

// $XDG_RUNTIME_DIR/tsmpc-launch-<project>.json when that directory exists, else /tmp/...
std::filesystem::path state_file_path(const std::string& project);

// Removes /dev/shm/fastrtps_* (and fast_datasharing_*) files modified at or after `since` that
// no living process has open or mapped; runs `fastdds shm clean` first when available.
// Returns the number of files removed by the native pass.
int clean_shm(std::chrono::system_clock::time_point since, const std::filesystem::path& shm_dir = "/dev/shm");

}  // namespace tsmpc::launch
