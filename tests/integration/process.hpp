#pragma once
// Child processes for integration tests (on proc::Child: pidfd waits, no sleeps): each is
// terminated and reaped by its destructor.
#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "proc/process.hpp"

namespace tsmpc::test {

class Process {
 public:
  // `cwd` empty: this process's working directory.
  Process(const std::string& name, const std::vector<std::string>& argv, const std::string& log_file,
          const std::string& cwd = {});
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return child_.pid(); }
  const std::string& name() const { return name_; }
  const std::string& log_file() const { return log_; }
  // Waits for exit (pidfd poll); returns the exit code (128+sig if killed) or nullopt on timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout);
  bool running() const { return child_.running(); }
  void signal(int sig);
  // SIGCONT + SIGTERM, wait up to `grace`, then SIGKILL and reap.
  void terminate(std::chrono::milliseconds grace = std::chrono::milliseconds(5000));

 private:
  std::string name_, log_;
  proc::Child child_;
};

// A DDS domain id in [100, 230] that no other running test holds (claimed with a lock file
// in /tmp/tsmpc-test-domains; the hash of the test's name is only the first candidate).
int domain_for(const std::string& test_name);

// Removes the Fast DDS shared-memory files no live process holds: `fastdds shm clean` (it only
// deletes segments whose lock is free, so tests running in parallel are not disturbed), then,
// with a domain, that domain's port files nobody holds (a killed process leaves its ports and
// their named mutexes, which `fastdds shm clean` does not remove). Call with the domain only
// while holding it (domain_for): no other test uses its ports.
void clean_shm(int domain = -1);

std::string read_file(const std::string& path);

// Realtime runs need the scenario's Ts to equal the wall-clock period (the plant refuses anything
// else): writes a copy of the system file `src` with `Ts: 0.1` replaced by `Ts: <ts>` into `dir`
// and returns its path.
std::string system_with_ts(const std::string& src, const std::string& ts, const std::string& dir);

}  // namespace tsmpc::test
