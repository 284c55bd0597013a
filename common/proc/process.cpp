#include "proc/process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <system_error>

extern char** environ;

namespace tsmpc::proc {

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// Direct system calls: glibc 2.36's <sys/pidfd.h> lacks extern "C" (its wrappers do not link
// from C++), and it has no P_PIDFD id type for waitid.
constexpr idtype_t kPidfd = static_cast<idtype_t>(3);  // P_PIDFD (Linux 5.4)
int pidfd_open(pid_t pid) { return static_cast<int>(::syscall(SYS_pidfd_open, pid, 0)); }
int pidfd_send_signal(int pidfd, int sig) { return static_cast<int>(::syscall(SYS_pidfd_send_signal, pidfd, sig, nullptr, 0)); }

[[noreturn]] void fail(const std::string& stage, const std::string& what, int err) {
  throw SpawnError(stage + " " + what + ": " + std::strerror(err), stage, err);
}

// A descriptor above the standard streams, close-on-exec (a parent started with a closed
// stdout would otherwise get fd 1 for a log file, and the child's dup2 onto 1 would be a no-op
// that keeps CLOEXEC).
Fd high_fd(int fd, const std::string& what) {
  if (fd < 0) fail("open", what, errno);
  if (fd > STDERR_FILENO) return Fd(fd);
  const int h = ::fcntl(fd, F_DUPFD_CLOEXEC, STDERR_FILENO + 1);
  const int e = errno;
  ::close(fd);
  if (h < 0) fail("open", what, e);
  return Fd(h);
}

Fd open_stream(const Stream& s, bool output) {
  switch (s.kind) {
    case Stream::Kind::null:
      return high_fd(::open("/dev/null", (output ? O_WRONLY : O_RDONLY) | O_CLOEXEC), "/dev/null");
    case Stream::Kind::file: {
      const int flags = output ? (O_WRONLY | O_CREAT | (s.append ? O_APPEND : O_TRUNC)) : O_RDONLY;
      return high_fd(::open(s.path.c_str(), flags | O_CLOEXEC, 0644), s.path.string());
    }
    default:
      return Fd();
  }
}

struct Pipe {
  Fd read, write;
};
Pipe make_pipe() {
  int p[2];
  if (::pipe2(p, O_CLOEXEC) < 0) fail("pipe", "", errno);
  Fd r = high_fd(p[0], "pipe"), w = high_fd(p[1], "pipe");
  return {std::move(r), std::move(w)};
}

// What the child reports through the exec pipe before it _exits.
struct ChildError {
  int stage;  // index into kStages
  int err;
};
constexpr const char* kStages[] = {"setpgid", "setsid", "dup2", "chdir", "exec"};

[[noreturn]] void child_fail(int report_fd, int stage, int err) {
  const ChildError e{stage, err};
  [[maybe_unused]] const ssize_t n = ::write(report_fd, &e, sizeof e);
  ::_exit(127);
}

Exit exit_of(const siginfo_t& si) {
  if (si.si_code == CLD_EXITED) return {false, si.si_status};
  return {true, si.si_status};  // CLD_KILLED, CLD_DUMPED
}

}  // namespace

Fd& Fd::operator=(Fd&& o) noexcept {
  if (this != &o) {
    reset();
    fd_ = o.release();
  }
  return *this;
}

void Fd::reset() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::filesystem::path find_in_path(const std::string& name, const std::string& path) {
  if (name.find('/') != std::string::npos) return name;
  std::stringstream ss(path);
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    const std::string cand = (dir.empty() ? std::string(".") : dir) + "/" + name;
    struct stat st {};
    if (::stat(cand.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(cand.c_str(), X_OK) == 0) return cand;
  }
  return {};
}

namespace {

// Everything the child needs, built before fork: after it the child may only make
// async-signal-safe calls. Built in place (argv and envp point into it and into o.argv).
struct ExecImage {
  std::vector<std::string> env_s;
  std::vector<char*> argv, envp;
  std::string exe, cwd;

  explicit ExecImage(const Options& o) : exe(o.argv[0]), cwd(o.cwd.string()) {
    for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
      const std::string_view kv = *e;
      const auto eq = kv.find('=');
      if (eq != std::string_view::npos && o.env.count(std::string(kv.substr(0, eq))) != 0) continue;
      env_s.emplace_back(kv);
    }
    for (const auto& [k, v] : o.env) env_s.push_back(k + "=" + v);
    for (const auto& a : o.argv) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    for (auto& e : env_s) envp.push_back(e.data());
    envp.push_back(nullptr);
    if (o.search_path) {
      const auto p = o.env.find("PATH");
      const char* inherited = std::getenv("PATH");
      const std::string path = p != o.env.end() ? p->second : (inherited != nullptr ? inherited : "/usr/bin:/bin");
      exe = find_in_path(o.argv[0], path).string();
      if (exe.empty()) throw SpawnError(o.argv[0] + ": not found in PATH (" + path + ")", "exec", ENOENT);
    }
  }
  ExecImage(const ExecImage&) = delete;
  ExecImage& operator=(const ExecImage&) = delete;
};

// The child's standard streams after fork (-1: inherit).
struct ChildFds {
  int in = -1, out = -1, err = -1;
  bool err_to_out = false;
};

// In the child, after fork: group or session, parent-death signal, signal mask, streams, cwd,
// exec. Async-signal-safe calls only; a failure is reported on `rep` and the child exits.
[[noreturn]] void exec_child(const Options& o, const ExecImage& img, const ChildFds& fds, pid_t parent, int rep) {
  if (o.group == Group::own_group && ::setpgid(0, 0) < 0) child_fail(rep, 0, errno);
  if (o.group == Group::own_session && ::setsid() < 0) child_fail(rep, 1, errno);
  if (o.parent_death_signal != 0) {
    ::prctl(PR_SET_PDEATHSIG, o.parent_death_signal);
    if (::getppid() != parent) ::_exit(127);  // the parent is already gone
  }
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  ::signal(SIGPIPE, SIG_DFL);
  if (fds.in >= 0 && ::dup2(fds.in, STDIN_FILENO) < 0) child_fail(rep, 2, errno);
  if (fds.out >= 0 && ::dup2(fds.out, STDOUT_FILENO) < 0) child_fail(rep, 2, errno);
  if (fds.err_to_out && ::dup2(STDOUT_FILENO, STDERR_FILENO) < 0) child_fail(rep, 2, errno);
  if (fds.err >= 0 && ::dup2(fds.err, STDERR_FILENO) < 0) child_fail(rep, 2, errno);
  if (!img.cwd.empty() && ::chdir(img.cwd.c_str()) < 0) child_fail(rep, 3, errno);
  ::execve(img.exe.c_str(), img.argv.data(), img.envp.data());
  child_fail(rep, 4, errno);
}

}  // namespace

Child Child::spawn(const Options& o) {
  if (o.argv.empty()) throw std::invalid_argument("proc::Child::spawn: empty argv");
  if (o.in.kind == Stream::Kind::pipe || o.in.kind == Stream::Kind::to_stdout || o.out.kind == Stream::Kind::to_stdout)
    throw std::invalid_argument("proc::Child::spawn: unsupported stream (stdin: inherit, null or file; "
                                "to_stdout is for stderr)");
  const ExecImage img(o);

  Fd in = open_stream(o.in, false), out = open_stream(o.out, true), err = open_stream(o.err, true);
  Pipe out_pipe, err_pipe;
  if (o.out.kind == Stream::Kind::pipe) out_pipe = make_pipe();
  if (o.err.kind == Stream::Kind::pipe) err_pipe = make_pipe();
  const ChildFds fds{in.get(), out ? out.get() : out_pipe.write.get(), err ? err.get() : err_pipe.write.get(),
                     o.err.kind == Stream::Kind::to_stdout};
  Pipe report = make_pipe();

  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) fail("fork", o.argv[0], errno);
  if (pid == 0) exec_child(o, img, fds, parent, report.write.get());

  Child c;
  c.pid_ = pid;
  c.leads_group_ = o.group != Group::inherit;
  c.out_ = std::move(out_pipe.read);
  c.err_ = std::move(err_pipe.read);
  // Before the report is read, so that a failed exec is reaped through the same path.
  c.pidfd_ = Fd(pidfd_open(pid));
  if (!c.pidfd_) {
    const int e = errno;
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    c.pid_ = -1;
    fail("pidfd_open", o.argv[0], e);
  }
  report.write.reset();
  ChildError ce{};
  ssize_t n;
  while ((n = ::read(report.read.get(), &ce, sizeof ce)) < 0 && errno == EINTR) {
  }
  if (n > 0) {  // the child failed before or at exec and has _exited
    c.wait();
    const char* stage = ce.stage >= 0 && ce.stage < 5 ? kStages[ce.stage] : "exec";
    const std::string what = ce.stage == 3 ? img.cwd : ce.stage == 4 ? img.exe : o.argv[0];
    fail(stage, what, ce.err);
  }
  return c;
}

Child::Child(Child&& o) noexcept
    : pid_(o.pid_), leads_group_(o.leads_group_), pidfd_(std::move(o.pidfd_)), out_(std::move(o.out_)),
      err_(std::move(o.err_)), exit_(o.exit_) {
  o.pid_ = -1;
  o.exit_.reset();
}

Child& Child::operator=(Child&& o) noexcept {
  if (this != &o) {
    kill_and_reap();
    pid_ = o.pid_;
    leads_group_ = o.leads_group_;
    pidfd_ = std::move(o.pidfd_);
    out_ = std::move(o.out_);
    err_ = std::move(o.err_);
    exit_ = o.exit_;
    o.pid_ = -1;
    o.exit_.reset();
  }
  return *this;
}

Child::~Child() { kill_and_reap(); }

void Child::kill_and_reap() noexcept {
  if (running()) {
    signal_group(SIGKILL);
    reap(true);
  }
}

std::optional<Exit> Child::reap(bool block) {
  if (exit_ || pid_ <= 0) return exit_;
  siginfo_t si{};
  // First look without reaping: while the zombie leader exists its group id cannot be reused,
  // so the rest of the group can be killed safely.
  const int peek = WEXITED | WNOWAIT | (block ? 0 : WNOHANG);
  for (;;) {
    if (::waitid(kPidfd, static_cast<id_t>(pidfd_.get()), &si, peek) == 0) break;
    if (errno == EINTR) continue;
    exit_ = Exit{false, -1};  // ECHILD: reaped by someone else's waitpid(-1); the status is lost
    return exit_;
  }
  if (si.si_pid == 0) return std::nullopt;  // still running
  if (leads_group_) ::kill(-pid_, SIGKILL);
  while (::waitid(kPidfd, static_cast<id_t>(pidfd_.get()), &si, WEXITED) < 0 && errno == EINTR) {
  }
  exit_ = exit_of(si);
  return exit_;
}

std::optional<Exit> Child::try_wait() { return reap(false); }

std::optional<Exit> Child::wait(std::optional<milliseconds> timeout) {
  if (exit_ || pid_ <= 0) return exit_;
  if (!timeout) return reap(true);
  const auto deadline = Clock::now() + *timeout;
  for (;;) {
    const auto left = std::chrono::ceil<milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return try_wait();  // the deadline; one last look
    pollfd p{pidfd_.get(), POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left));
    if (r > 0) return reap(true);
    if (r < 0 && errno != EINTR) return try_wait();
  }
}

bool Child::signal(int sig) {
  if (!running()) return false;
  return pidfd_send_signal(pidfd_.get(), sig) == 0;
}

bool Child::signal_group(int sig) {
  if (!running()) return false;
  if (leads_group_ && ::kill(-pid_, sig) == 0) return true;
  return signal(sig);
}

Exit Child::terminate(milliseconds grace, int sig) {
  if (pid_ <= 0 && !exit_) throw std::logic_error("proc::Child::terminate: no child");
  if (exit_) return *exit_;
  signal_group(sig);
  signal_group(SIGCONT);
  if (auto e = wait(grace)) return *e;
  signal_group(SIGKILL);
  return *wait();
}

void Child::detach() {
  pid_ = -1;
  exit_.reset();
  pidfd_.reset();
  out_.reset();
  err_.reset();
}

Result run(const Options& o, std::optional<milliseconds> timeout, milliseconds grace) {
  if (o.err.kind == Stream::Kind::pipe)
    throw std::invalid_argument("proc::run: a piped stderr is not read; use Stream::to_stdout()");
  Child c = Child::spawn(o);
  Result res;
  const std::optional<Clock::time_point> deadline =
      timeout ? std::optional(Clock::now() + *timeout) : std::nullopt;
  Fd& out = c.stdout_pipe();
  char buf[8192];
  bool exited = false;
  while (!exited) {
    int wait_ms = -1;
    if (deadline) {
      const auto left = std::chrono::ceil<milliseconds>(*deadline - Clock::now()).count();
      if (left <= 0) {
        res.timed_out = true;
        break;
      }
      wait_ms = static_cast<int>(left);
    }
    pollfd p[2] = {{c.pidfd(), POLLIN, 0}, {out.get(), POLLIN, 0}};
    const int r = ::poll(p, out ? 2 : 1, wait_ms);
    if (r < 0 && errno != EINTR) throw std::system_error(errno, std::generic_category(), "poll");
    if (r <= 0) continue;
    if (out && p[1].revents != 0) {
      const ssize_t n = ::read(out.get(), buf, sizeof buf);
      if (n > 0) res.out.append(buf, static_cast<std::size_t>(n));
      else if (n == 0 || errno != EINTR) out.reset();
    }
    exited = p[0].revents != 0;
  }
  if (res.timed_out) {
    res.exit = c.terminate(grace);
  } else {
    res.exit = *c.wait();
  }
  // What the child wrote before it ended is in the pipe; a descendant that still holds the
  // write end does not keep us waiting.
  if (out) {
    ::fcntl(out.get(), F_SETFL, ::fcntl(out.get(), F_GETFL) | O_NONBLOCK);
    for (ssize_t n; (n = ::read(out.get(), buf, sizeof buf)) != 0;) {
      if (n > 0) res.out.append(buf, static_cast<std::size_t>(n));
      else if (errno != EINTR) break;
    }
  }
  return res;
}

std::filesystem::path self_path() {
  std::error_code ec;
  auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::system_error(ec, "cannot read /proc/self/exe");
  return p;
}

std::filesystem::path self_dir() { return self_path().parent_path(); }

std::filesystem::path sibling_program(const std::string& name) { return self_dir() / name; }

}  // namespace tsmpc::proc
