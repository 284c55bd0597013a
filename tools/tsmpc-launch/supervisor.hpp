// Native supervisor for a parsed compose Project: starts services in dependency order, prefixes
// their output, applies restart policies, stops everything in reverse order on SIGINT/SIGTERM.
#pragma once

#include "compose.hpp"

#include <sys/types.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tsmpc::launch {

// Owns a file descriptor; closes it on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd();
  [[nodiscard]] int get() const { return fd_; }
  int release() { const int f = fd_; fd_ = -1; return f; }
  void reset();
  explicit operator bool() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// Owns a child process that leads its own process group: on destruction, a child not yet reaped
// has its whole group SIGKILLed and is reaped.
class ChildProcess {
 public:
  ChildProcess() = default;
  explicit ChildProcess(pid_t pid) : pid_(pid) {}
  ChildProcess(ChildProcess&& o) noexcept : pid_(o.pid_) { o.pid_ = -1; }
  ChildProcess& operator=(ChildProcess&& o) noexcept;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess();
  [[nodiscard]] pid_t pid() const { return pid_; }
  void reaped() { pid_ = -1; }  // waitpid() returned it
  void kill_group(int sig) const;

 private:
  void reset();  // SIGKILL the group and reap, if not reaped yet
  pid_t pid_ = -1;
};

struct UpOptions {
  std::filesystem::path bin_dir;                  // prepended to PATH for the children
  std::optional<std::chrono::milliseconds> timeout;  // overrides every stop_grace_period
  std::string exit_with;                          // overrides x-tsmpc-exit-with when set
  std::string project;                            // project name (state file)
  std::filesystem::path state_file;               // empty: no state file
  bool clean_shm = true;
  std::FILE* out = stdout;                        // prefixed service output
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

// Directory of the running executable (/proc/self/exe).
std::filesystem::path self_dir();

}  // namespace tsmpc::launch
