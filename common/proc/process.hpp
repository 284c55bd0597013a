// Child processes for the tools, the benchmarks and the tests: one way to start a program
// (no shell), to wait for it with a timeout (pidfd: no polling sleeps, no pid-reuse races), to
// stop it and to reap it. No Fast DDS dependency.
// fork + execve rather than posix_spawn: posix_spawn cannot set a parent-death signal, which the
// launcher's services and tsmpc-reproduce's launcher rely on. The child runs only
// async-signal-safe calls between the two (everything else is prepared before the fork).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace tsmpc::proc {

// Owns a file descriptor; closes it on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { reset(); }
  [[nodiscard]] int get() const { return fd_; }
  int release() {
    const int f = fd_;
    fd_ = -1;
    return f;
  }
  void reset();
  explicit operator bool() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// Where one of the child's standard streams goes.
struct Stream {
  enum class Kind { inherit, null, file, pipe, to_stdout };
  Kind kind = Kind::inherit;
  std::filesystem::path path;  // Kind::file
  bool append = false;         // Kind::file: append instead of truncating

  static Stream inherit() { return {}; }
  static Stream null() { return {Kind::null, {}, false}; }
  static Stream file(std::filesystem::path p, bool append = false) { return {Kind::file, std::move(p), append}; }
  // The read end is kept by the Child (stdout_pipe() / stderr_pipe()).
  static Stream pipe() { return {Kind::pipe, {}, false}; }
  // stderr only: the same destination as stdout (one log of both).
  static Stream to_stdout() { return {Kind::to_stdout, {}, false}; }
};

enum class Group {
  inherit,      // the parent's process group
  own_group,    // leads a new process group (signal_group reaches its descendants)
  own_session,  // setsid(): detached from the parent's terminal and session
};

struct Options {
  // argv[0] is a path, or (with search_path) a bare name looked up in the child's PATH.
  std::vector<std::string> argv;
  bool search_path = false;
  // Set in the child over the inherited environment (the parent's own is not changed).
  std::map<std::string, std::string> env;
  std::filesystem::path cwd;  // empty: the parent's
  Stream in = Stream::null();  // inherit, null or file (read)
  Stream out = Stream::inherit();
  Stream err = Stream::inherit();
  Group group = Group::inherit;
  // PR_SET_PDEATHSIG: the signal the child gets when the spawning thread ends (0: none), so
  // that a parent killed with SIGKILL does not leave its children running.
  int parent_death_signal = 0;
};

// Why a child could not be started: fork, a redirection, chdir or exec failed (the child's
// errors come back through a close-on-exec pipe, so a missing program is an exception here,
// not an exit code 127 to interpret).
class SpawnError : public std::runtime_error {
 public:
  SpawnError(std::string what, std::string stage, int err)
      : std::runtime_error(std::move(what)), stage_(std::move(stage)), errno_(err) {}
  [[nodiscard]] const std::string& stage() const { return stage_; }  // "fork", "open", "chdir", "exec", ...
  [[nodiscard]] int error() const { return errno_; }

 private:
  std::string stage_;
  int errno_ = 0;
};

// How a child ended.
struct Exit {
  bool signaled = false;  // killed by signal `value`; else exited with code `value`
  int value = 0;
  // The shell's convention: the exit code, or 128 + the signal.
  [[nodiscard]] int code() const { return signaled ? 128 + value : value; }
  [[nodiscard]] bool success() const { return !signaled && value == 0; }
};

// A started child. The destructor never leaves a zombie or a stray process: a child not yet
// reaped (and not detached) is SIGKILLed, with its process group when it leads one, and reaped.
// When a group leader is found exited, the rest of its group is SIGKILLed before the leader is
// reaped (the unreaped leader keeps the group id from being reused), so nothing of it lingers.
// Waits go through the child's pidfd; signals use pidfd_send_signal, so they never reach a
// recycled pid. Not thread-safe: one thread owns a Child.
class Child {
 public:
  // Throws SpawnError.
  static Child spawn(const Options& options);

  Child() = default;
  Child(Child&& o) noexcept;
  Child& operator=(Child&& o) noexcept;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child();

  [[nodiscard]] pid_t pid() const { return pid_; }
  // Readable (POLLIN) once the child has exited: for callers that poll many descriptors.
  [[nodiscard]] int pidfd() const { return pidfd_.get(); }
  [[nodiscard]] bool running() const { return pid_ > 0 && !exit_; }
  [[nodiscard]] const std::optional<Exit>& exit() const { return exit_; }
  // Read ends of Stream::pipe() outputs (invalid Fd otherwise); the caller may take them.
  Fd& stdout_pipe() { return out_; }
  Fd& stderr_pipe() { return err_; }

  // Reaps the child if it has exited; never blocks.
  std::optional<Exit> try_wait();
  // Waits up to `timeout` (nullopt: no limit); nullopt if still running then.
  std::optional<Exit> wait(std::optional<std::chrono::milliseconds> timeout = std::nullopt);
  // False once the child has been reaped (or detached).
  bool signal(int sig);
  // The whole group when the child leads one, else the child only.
  bool signal_group(int sig);
  // `sig` to the group (or the child), SIGCONT so that a stopped child can act on it, up to
  // `grace` for it to exit, then SIGKILL; returns how it ended (it is reaped).
  Exit terminate(std::chrono::milliseconds grace, int sig = SIGTERM);
  // Gives the process up: it runs on, and this object neither kills nor reaps it.
  void detach();

 private:
  void kill_and_reap() noexcept;
  std::optional<Exit> reap(bool block);

  pid_t pid_ = -1;
  bool leads_group_ = false;
  Fd pidfd_, out_, err_;
  std::optional<Exit> exit_;
};

struct Result {
  Exit exit;
  std::string out;         // what the child wrote to a Stream::pipe() stdout (and stderr with to_stdout)
  bool timed_out = false;  // stopped after the timeout (terminate with `grace`)
};

// Runs a program to its end. With options.out == Stream::pipe() its output is read fully into
// Result::out while it runs (stderr too when err is Stream::to_stdout(); a piped stderr is
// discarded). After `timeout` the child is terminated (SIGTERM, `grace`, SIGKILL).
Result run(const Options& options, std::optional<std::chrono::milliseconds> timeout = std::nullopt,
           std::chrono::milliseconds grace = std::chrono::seconds(5));

// `name` searched through the ':'-separated `path` (an empty entry is the current directory);
// a name with a '/' is returned as it is. Empty if nothing executable is found.
std::filesystem::path find_in_path(const std::string& name, const std::string& path);

// The running executable (/proc/self/exe); throws std::system_error if it cannot be read.
std::filesystem::path self_path();
// The directory of the running executable.
std::filesystem::path self_dir();
// A program installed next to the running executable (it may not exist).
std::filesystem::path sibling_program(const std::string& name);

}  // namespace tsmpc::proc
