#include "supervisor.hpp"

#include <tsmpc/dds/shm.hpp>

#include "proc/exit_code.hpp"
#include "proc/files.hpp"
#include "proc/process.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

namespace tsmpc::launch {

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using proc::Fd;

// ---------------------------------------------------------------------------- helpers

// The fields of /proc/PID/stat the launcher reads; nullopt when the process is gone.
struct ProcStat {
  char state = '?';                   // field 3: R, S, D, Z, ...
  long ppid = 0;                      // field 4
  unsigned long long start_ticks = 0;  // field 22: start time in clock ticks since boot
};

std::optional<ProcStat> read_proc_stat(const std::string& pid) {
  std::ifstream f("/proc/" + pid + "/stat");
  std::string line;
  if (!std::getline(f, line)) return std::nullopt;
  const auto rp = line.rfind(')');  // the command name may hold spaces and parentheses
  if (rp == std::string::npos || rp + 2 >= line.size()) return std::nullopt;
  std::istringstream rest(line.substr(rp + 2));
  ProcStat st;
  std::string field;
  for (int i = 3; i <= 22 && rest >> field; ++i) {
    if (i == 3) st.state = field[0];
    else if (i == 4) st.ppid = std::stol(field);
    else if (i == 22) st.start_ticks = std::stoull(field);
  }
  return st;
}

// The start time of pid in clock ticks since boot, 0 if unavailable.
unsigned long long proc_start_time(pid_t pid) {
  const auto st = read_proc_stat(std::to_string(pid));
  return st ? st->start_ticks : 0;
}

bool pid_alive(pid_t pid, unsigned long long start_time) {
  if (pid <= 0) return false;
  if (::kill(pid, 0) < 0 && errno != EPERM) return false;
  const auto st = read_proc_stat(std::to_string(pid));
  if (st && st->state == 'Z') return false;
  return start_time == 0 || (st && st->start_ticks == start_time);
}

std::string format_duration(double seconds) {
  if (seconds < 0) seconds = 0;
  const auto s = static_cast<long long>(seconds);
  char buf[64];
  if (s < 60) std::snprintf(buf, sizeof buf, "%llds", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%lldm%02llds", s / 60, s % 60);
  else std::snprintf(buf, sizeof buf, "%lldh%02lldm", s / 3600, (s / 60) % 60);
  return buf;
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string exit_description(const proc::Exit& e) {
  if (!e.signaled) return "exited with code " + std::to_string(e.value);
  return "killed by " + signal_name(e.value) + " (code " + std::to_string(e.code()) + ")";
}

// Restores the signal mask and SIGPIPE disposition on scope exit.
class SignalScope {
 public:
  SignalScope() {
    sigemptyset(&set_);
    for (int s : {SIGINT, SIGTERM, SIGHUP, SIGCHLD}) sigaddset(&set_, s);
    ::sigprocmask(SIG_BLOCK, &set_, &old_);
    fd_ = Fd(::signalfd(-1, &set_, SFD_CLOEXEC | SFD_NONBLOCK));
    if (!fd_) throw std::runtime_error(std::string("signalfd: ") + std::strerror(errno));
    old_pipe_ = ::signal(SIGPIPE, SIG_IGN);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;
  ~SignalScope() {
    ::signal(SIGPIPE, old_pipe_);
    ::sigprocmask(SIG_SETMASK, &old_, nullptr);
  }
  [[nodiscard]] int fd() const { return fd_.get(); }

 private:
  sigset_t set_{}, old_{};
  Fd fd_;
  void (*old_pipe_)(int) = SIG_DFL;
};

// ---------------------------------------------------------------------------- supervisor

enum class State { Waiting, Running, Restarting, Stopping, Exited, Stopped, Skipped };

const char* state_name(State s) {
  switch (s) {
    case State::Waiting: return "waiting";
    case State::Running: return "running";
    case State::Restarting: return "restarting";
    case State::Stopping: return "stopping";
    case State::Exited: return "exited";
    case State::Stopped: return "stopped";
    case State::Skipped: return "not-started";
  }
  return "?";
}

bool is_final(State s) { return s == State::Exited || s == State::Stopped || s == State::Skipped; }

struct Runtime {
  const Service* svc = nullptr;
  State state = State::Waiting;
  proc::Child child;
  unsigned long long start_ticks = 0;
  int restarts = 0;
  int last_exit = -1;
  bool ever_started = false;
  bool signalled = false;  // stop signal sent
  std::string container;   // engine runs: this start's container name
  bool container_up = false;  // its start event was seen (signals can be forwarded)
  bool killed = false;     // SIGKILL sent
  std::string last_error;  // its last output line that reports an error (the cause a bad-input exit names)
  Clock::time_point started{}, restart_at{}, kill_at{};
  double started_wall = 0;
  milliseconds backoff{100};
};

struct Stream {
  Fd fd;
  std::string buf;
  std::size_t svc = 0;
};

class Supervisor {
 public:
  Supervisor(const Project& p, const UpOptions& o) : project_(p), opt_(o) {
    exit_with_ = opt_.exit_with.empty() ? p.exit_with : opt_.exit_with;
    tty_ = ::isatty(::fileno(opt_.out)) == 1;
    for (const auto& s : p.services) {
      rt_.emplace_back();
      rt_.back().svc = &s;
      width_ = std::max(width_, s.name.size());
    }
    const char* path = std::getenv("PATH");
    path_ = opt_.bin_dir.empty() ? std::string(path ? path : "/usr/bin:/bin")
                                 : opt_.bin_dir.string() + ":" + (path ? path : "/usr/bin:/bin");
  }
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;
  ~Supervisor() {
    if (!opt_.state_file.empty()) {
      std::error_code ec;
      std::filesystem::remove(opt_.state_file, ec);
    }
  }

  int run();

 private:
  std::size_t index_of(const std::string& name) const {
    for (std::size_t i = 0; i < rt_.size(); ++i)
      if (rt_[i].svc->name == name) return i;
    return rt_.size();
  }
  void print_line(std::size_t svc, std::string_view line);
  void start_ready();
  void spawn(Runtime& r);
  void on_exit(Runtime& r, const proc::Exit& e);
  void begin_stop(const std::string& reason);
  void advance_stop();
  void force_kill();
  void reap();
  void read_stream(Stream& s, bool& eof);
  void write_state();
  // Engine runs: the CLI forwards signals only to a running container, so a stop signal waits
  // for the container's start event (start_events_argv), unless the event stream is gone.
  [[nodiscard]] bool holds_signal(const Runtime& r) const {
    return opt_.engine != Engine::Native && !r.container_up && events_.running();
  }
  void start_events();
  void read_events(bool& eof);
  [[nodiscard]] int next_timeout_ms(const std::optional<Clock::time_point>& drain_deadline) const;
  void poll_once(int signal_fd, int timeout_ms);
  void read_signals(int signal_fd);
  void fire_timers(Clock::time_point now);
  void remove_containers();
  void release_held_signals();
  [[nodiscard]] milliseconds grace(const Runtime& r) const {
    return opt_.timeout ? *opt_.timeout : r.svc->stop_grace_period;
  }

  const Project& project_;
  const UpOptions& opt_;
  std::vector<Runtime> rt_;
  std::vector<Stream> streams_;
  std::string exit_with_;
  std::string path_;
  std::size_t width_ = 0;
  bool stopping_ = false;
  int stop_requests_ = 0;
  bool failure_ = false;
  bool bad_input_ = false;  // a service exited with code 2
  bool tty_ = false;        // the output is a terminal (keeps the services' colours)
  std::optional<int> exit_with_code_;
  bool dirty_ = true;
  std::vector<std::string> containers_;  // every container name started (engine runs)
  proc::Child events_;                   // engine runs: start events of this project's containers
  std::string events_buf_;
};

void Supervisor::start_events() {
  proc::Options o;
  // From a second before any container of ours: the engine replays earlier starts.
  const auto since = std::chrono::duration_cast<std::chrono::seconds>(
                         std::chrono::system_clock::now().time_since_epoch()).count() - 1;
  o.argv = start_events_argv(opt_.engine, opt_.project, since);
  o.search_path = true;
  o.env["PATH"] = path_;
  o.in = proc::Stream::null();
  o.out = proc::Stream::pipe();
  o.err = proc::Stream::null();
  o.group = proc::Group::own_group;
  o.parent_death_signal = SIGKILL;
  try {
    events_ = proc::Child::spawn(o);
    ::fcntl(events_.stdout_pipe().get(), F_SETFL, ::fcntl(events_.stdout_pipe().get(), F_GETFL) | O_NONBLOCK);
  } catch (const proc::SpawnError& e) {
    spdlog::warn("{} events: {}; stop signals go to the CLIs at once (lost by a container still starting)",
                 engine_program(opt_.engine), e.what());
  }
}

void Supervisor::read_events(bool& eof) {
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(events_.stdout_pipe().get(), buf, sizeof buf);
    if (n > 0) {
      events_buf_.append(buf, static_cast<std::size_t>(n));
      for (std::size_t nl; (nl = events_buf_.find('\n')) != std::string::npos; events_buf_.erase(0, nl + 1)) {
        const std::string name = events_buf_.substr(0, nl);
        for (auto& r : rt_) {
          if (r.container != name || r.container_up) continue;
          r.container_up = true;
          if (r.state == State::Stopping && !r.signalled && !r.killed) {
            spdlog::info("{}: container running; sending {}", r.svc->name, r.svc->stop_signal_name);
            r.child.signal_group(r.svc->stop_signal);
            r.signalled = true;
          }
        }
      }
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) eof = true;
    return;
  }
}

// The event stream ended (the engine failed?): held signals go out now, as without it.
void Supervisor::release_held_signals() {
  for (auto& r : rt_) {
    if (r.state == State::Stopping && !r.signalled && !r.killed && r.child.running()) {
      r.child.signal_group(r.svc->stop_signal);
      r.signalled = true;
    }
  }
}

// Fast DDS colours its log lines; a log file or a pipe gets them without the escapes.
std::string without_ansi(std::string_view line) {
  std::string out;
  out.reserve(line.size());
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (line[i] == '\x1b' && i + 1 < line.size() && line[i + 1] == '[') {
      std::size_t j = i + 2;
      while (j < line.size() && !(line[j] >= '@' && line[j] <= '~')) ++j;
      i = j;
      continue;
    }
    out += line[i];
  }
  return out;
}

void Supervisor::print_line(std::size_t svc, std::string_view raw) {
  if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);
  const std::string line = tty_ ? std::string(raw) : without_ansi(raw);
  if (line.find("error") != std::string::npos) rt_[svc].last_error = without_ansi(line);
  std::string out = rt_[svc].svc->name;
  out.resize(width_, ' ');
  out += " | ";
  out += line;
  out += '\n';
  std::fwrite(out.data(), 1, out.size(), opt_.out);
  std::fflush(opt_.out);
}

void Supervisor::start_ready() {
  if (stopping_) return;
  for (auto& r : rt_) {
    if (r.state != State::Waiting) continue;
    bool ready = true;
    for (const auto& d : r.svc->depends_on) {
      const Runtime& dep = rt_[index_of(d.service)];
      if (d.condition == DependCondition::Started) {
        if (dep.state == State::Skipped) {
          spdlog::error("{}: not started: dependency '{}' was not started", r.svc->name, d.service);
          r.state = State::Skipped;
          failure_ = true;
          dirty_ = true;
          ready = false;
          break;
        }
        if (!dep.ever_started) ready = false;
      } else {
        if (dep.state == State::Exited && dep.last_exit == 0) continue;
        if (is_final(dep.state)) {
          spdlog::error("{}: not started: dependency '{}' did not complete successfully (exit code {})",
                        r.svc->name, d.service, dep.last_exit);
          r.state = State::Skipped;
          failure_ = true;
          dirty_ = true;
          ready = false;
          break;
        }
        ready = false;
      }
    }
    if (ready) spawn(r);
  }
}

void Supervisor::spawn(Runtime& r) {
  const Service& s = *r.svc;

  // Child environment: the launcher's, PATH with --bin-dir first, then the service's.
  proc::Options o;
  o.argv = s.argv();
  o.search_path = true;
  o.env["PATH"] = path_;
  for (const auto& [k, v] : s.environment) o.env[k] = v;
  o.in = proc::Stream::null();
  o.out = proc::Stream::pipe();
  o.err = proc::Stream::pipe();
  o.group = proc::Group::own_group;  // stop signals reach the service's whole group
  o.parent_death_signal = SIGKILL;   // a SIGKILLed launcher leaves no service behind

  if (opt_.engine != Engine::Native) {
    // The service is the engine CLI in the foreground; working_dir is a path in the container.
    ContainerRun run;
    run.engine = opt_.engine;
    run.name = opt_.project + "-" + s.name + "-" + std::to_string(::getpid()) + "-" +
               std::to_string(r.restarts);
    run.image = opt_.image;
    run.labels = {project_label(opt_.project)};
    run.env = opt_.container_env;
    o.argv = container_argv(s, project_, run);
    containers_.push_back(run.name);
    r.container = run.name;
    r.container_up = false;
    // A SIGKILLed launcher: the CLI hands the stop signal to the service, whose exit then lets
    // `run --rm` remove the container (a SIGKILL would leave it running, unsupervised).
    o.parent_death_signal = s.stop_signal;
  }
  o.cwd = opt_.engine == Engine::Native ? s.working_dir : std::filesystem::path();
  if (!o.cwd.empty() && !std::filesystem::is_directory(o.cwd)) {
    spdlog::warn("{}: working_dir '{}' does not exist here; using the launcher's directory",
                 s.name, o.cwd.string());
    o.cwd.clear();
  }

  r.ever_started = true;
  r.started = Clock::now();
  r.started_wall = wall_seconds();
  r.signalled = r.killed = false;
  dirty_ = true;

  if (proc::find_in_path(o.argv[0], o.env["PATH"]).empty()) {
    spdlog::error("{}: executable '{}' not found in PATH ({})", s.name, o.argv[0], o.env["PATH"]);
    r.state = State::Running;
    on_exit(r, proc::Exit{false, 127});
    return;
  }
  try {
    r.child = proc::Child::spawn(o);
  } catch (const proc::SpawnError& e) {
    // Like a shell: 127 when the program is missing, 126 when it cannot be run.
    spdlog::error("{}: cannot start: {}", s.name, e.what());
    r.state = State::Running;
    on_exit(r, proc::Exit{false, e.stage() == "exec" && e.error() == ENOENT ? 127 : 126});
    return;
  }
  const pid_t pid = r.child.pid();
  r.start_ticks = proc_start_time(pid);
  r.state = State::Running;
  for (Fd* f : {&r.child.stdout_pipe(), &r.child.stderr_pipe()}) {
    ::fcntl(f->get(), F_SETFL, ::fcntl(f->get(), F_GETFL) | O_NONBLOCK);
    streams_.push_back(Stream{std::move(*f), {}, static_cast<std::size_t>(&r - rt_.data())});
  }
  if (r.restarts == 0) spdlog::info("{}: started (pid {})", s.name, pid);
  else spdlog::info("{}: restarted (pid {}, restart {})", s.name, pid, r.restarts);
}

// The child is reaped (with the rest of its group: like a container, proc::Child).
void Supervisor::on_exit(Runtime& r, const proc::Exit& status) {
  const Service& s = *r.svc;
  const int code = status.code();
  r.last_exit = code;
  r.start_ticks = 0;
  dirty_ = true;
  const auto ran = Clock::now() - r.started;

  if (r.state == State::Stopping || stopping_) {
    spdlog::info("{}: {} (stopped)", s.name, exit_description(status));
    r.state = State::Stopped;
    return;
  }
  if (code == to_int(ExitCode::bad_input)) {
    // Its input is wrong: a restart reads the same input again. The deployment cannot run as
    // configured, so it stops now, naming the cause (the service's error line, read to the end).
    for (auto& st : streams_)
      if (rt_[st.svc].svc == r.svc) {
        bool eof = false;
        read_stream(st, eof);
      }
    r.state = State::Exited;
    failure_ = bad_input_ = true;
    spdlog::error("{}: exited with code 2 (bad input; not restarted): {}", s.name,
                  r.last_error.empty() ? std::string("see its output above") : r.last_error);
    if (s.name == exit_with_) exit_with_code_ = code;
    begin_stop("'" + s.name + "' refused its input");
    return;
  }
  bool restart = false;
  if (s.restart == RestartPolicy::Always) restart = true;
  else if (s.restart == RestartPolicy::OnFailure && code != 0)
    restart = s.max_restarts < 0 || r.restarts < s.max_restarts;

  if (restart) {
    if (ran > std::chrono::seconds(10)) r.backoff = milliseconds(100);
    ++r.restarts;
    r.state = State::Restarting;
    r.restart_at = Clock::now() + r.backoff;
    const std::string limit = s.max_restarts < 0 ? "" : "/" + std::to_string(s.max_restarts);
    spdlog::warn("{}: {}; restarting in {} ms (restart {}{}, policy {})", s.name,
                 exit_description(status), r.backoff.count(), r.restarts, limit,
                 s.restart_string());
    r.backoff = std::min(r.backoff * 2, milliseconds(2000));
    return;
  }
  r.state = State::Exited;
  if (code != 0) {
    failure_ = true;
    if (s.restart == RestartPolicy::OnFailure)
      spdlog::error("{}: {}; restart limit reached ({} restarts)", s.name, exit_description(status),
                    r.restarts);
    else
      spdlog::error("{}: {}", s.name, exit_description(status));
  } else {
    spdlog::info("{}: {}", s.name, exit_description(status));
  }
  if (s.name == exit_with_) {
    exit_with_code_ = code;
    begin_stop("'" + s.name + "' exited (exit-with)");
  }
}

void Supervisor::begin_stop(const std::string& reason) {
  if (!stopping_) spdlog::info("stopping all services: {}", reason);
  stopping_ = true;
  dirty_ = true;
  for (auto& r : rt_) {
    if (r.state == State::Waiting) r.state = State::Skipped;
    if (r.state == State::Restarting) r.state = State::Stopped;
  }
  advance_stop();
}

// Reverse dependency order: a service is signalled once no running service depends on it.
void Supervisor::advance_stop() {
  if (!stopping_) return;
  for (auto& r : rt_) {
    if (r.state != State::Running || r.signalled) continue;
    bool dependents_down = true;
    for (const auto& other : rt_) {
      if (other.state != State::Running && other.state != State::Stopping) continue;
      for (const auto& d : other.svc->depends_on)
        if (d.service == r.svc->name) dependents_down = false;
    }
    if (!dependents_down) continue;
    const auto g = grace(r);
    r.state = State::Stopping;
    r.kill_at = Clock::now() + g;
    dirty_ = true;
    if (holds_signal(r)) {
      spdlog::info("{}: stopping ({} once its container runs, grace {} ms)", r.svc->name,
                   r.svc->stop_signal_name, g.count());
      continue;
    }
    spdlog::info("{}: stopping ({}, grace {} ms)", r.svc->name, r.svc->stop_signal_name, g.count());
    r.child.signal_group(r.svc->stop_signal);
    r.signalled = true;
  }
}

void Supervisor::force_kill() {
  for (auto& r : rt_) {
    if ((r.state == State::Running || r.state == State::Stopping) && !r.killed) {
      spdlog::warn("{}: killing (SIGKILL)", r.svc->name);
      r.child.signal_group(SIGKILL);
      r.killed = true;
      r.state = State::Stopping;
    }
  }
}

void Supervisor::reap() {
  for (;;) {
    // Look first (WNOWAIT): a service is reaped by its proc::Child, which also takes its group.
    siginfo_t si{};
    if (::waitid(P_ALL, 0, &si, WEXITED | WNOHANG | WNOWAIT) < 0 || si.si_pid == 0) return;
    bool ours = false;
    if (events_.running() && events_.pid() == si.si_pid) {
      ours = true;
      (void)events_.try_wait();
      if (!events_.running()) release_held_signals();
    }
    for (auto& r : rt_) {
      if (r.child.running() && r.child.pid() == si.si_pid) {
        ours = true;
        if (const auto e = r.child.try_wait()) on_exit(r, *e);
        break;
      }
    }
    // Other pids: orphaned grandchildren reparented to us (we are a child subreaper).
    if (!ours) ::waitpid(si.si_pid, nullptr, 0);
  }
}

void Supervisor::read_stream(Stream& s, bool& eof) {
  char buf[8192];
  for (;;) {
    const ssize_t n = ::read(s.fd.get(), buf, sizeof buf);
    if (n > 0) {
      s.buf.append(buf, static_cast<std::size_t>(n));
      std::size_t start = 0;
      for (std::size_t nl; (nl = s.buf.find('\n', start)) != std::string::npos; start = nl + 1)
        print_line(s.svc, std::string_view(s.buf).substr(start, nl - start));
      s.buf.erase(0, start);
      if (s.buf.size() > 65536) {  // a very long line without newline: flush it
        print_line(s.svc, s.buf);
        s.buf.clear();
      }
      continue;
    }
    if (n == 0) {
      if (!s.buf.empty()) print_line(s.svc, s.buf);
      s.buf.clear();
      eof = true;
      return;
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) eof = true;
    return;
  }
}

void Supervisor::write_state() {
  if (!dirty_ || opt_.state_file.empty()) return;
  dirty_ = false;
  nlohmann::json services = nlohmann::json::array();
  for (const auto& r : rt_)
    services.push_back({{"name", r.svc->name},
                        {"pid", r.child.running() ? r.child.pid() : 0},
                        {"start_ticks", r.start_ticks},
                        {"state", state_name(r.state)},
                        {"restarts", r.restarts},
                        {"started_at", r.started_wall},
                        {"exit_code", r.last_exit}});
  const nlohmann::json j = {{"project", opt_.project},
                            {"compose_file", project_.file.string()},
                            {"launcher_pid", ::getpid()},
                            {"launcher_start", proc_start_time(::getpid())},
                            {"stopping", stopping_},
                            {"services", std::move(services)}};
  try {
    // Names and paths are not guaranteed UTF-8: replace what is not rather than throw.
    proc::write_file_replacing(opt_.state_file, j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  } catch (const std::runtime_error& e) {
    spdlog::warn("cannot write state file: {}", e.what());
  }
}

// Milliseconds to the nearest timer (restarts, SIGKILL deadlines, the drain); -1: none.
int Supervisor::next_timeout_ms(const std::optional<Clock::time_point>& drain_deadline) const {
  std::optional<Clock::time_point> next = drain_deadline;
  auto consider = [&](Clock::time_point t) { if (!next || t < *next) next = t; };
  for (const auto& r : rt_) {
    if (r.state == State::Restarting) consider(r.restart_at);
    if (r.state == State::Stopping && !r.killed) consider(r.kill_at);
  }
  if (!next) return -1;
  return static_cast<int>(
      std::max<long long>(0, std::chrono::duration_cast<milliseconds>(*next - Clock::now()).count() + 1));
}

// Waits for output, engine events or a signal (or the timeout), then handles what came.
void Supervisor::poll_once(int signal_fd, int timeout_ms) {
  std::vector<pollfd> pfds;
  pfds.push_back({signal_fd, POLLIN, 0});
  for (const auto& s : streams_) pfds.push_back({s.fd.get(), POLLIN, 0});
  const bool events_open = events_.running() && events_.stdout_pipe();
  if (events_open) pfds.push_back({events_.stdout_pipe().get(), POLLIN, 0});
  const int n = ::poll(pfds.data(), pfds.size(), timeout_ms);
  if (n < 0 && errno != EINTR) throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
  if (events_open && pfds.back().revents != 0) {
    bool eof = false;
    read_events(eof);
    if (eof) {
      spdlog::warn("{} events ended: stop signals go to the CLIs at once", engine_program(opt_.engine));
      events_.terminate(milliseconds(1000));
      release_held_signals();
    }
    pfds.pop_back();
  }

  // Output first, so that what a process printed comes before the news of its exit.
  std::vector<std::size_t> closed;
  for (std::size_t i = 1; i < pfds.size(); ++i) {
    if (pfds[i].revents == 0) continue;
    bool eof = false;
    read_stream(streams_[i - 1], eof);
    if (eof) closed.push_back(i - 1);
  }
  for (auto it = closed.rbegin(); it != closed.rend(); ++it)
    streams_.erase(streams_.begin() + static_cast<std::ptrdiff_t>(*it));

  if (pfds[0].revents & POLLIN) read_signals(signal_fd);
  reap();  // cheap; also covers a SIGCHLD coalesced with other signals
}

// A first stop signal stops the project in order; a second kills everything.
void Supervisor::read_signals(int signal_fd) {
  signalfd_siginfo si{};
  while (::read(signal_fd, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
    const int signo = static_cast<int>(si.ssi_signo);
    if (signo == SIGCHLD) continue;
    ++stop_requests_;
    if (stop_requests_ == 1) {
      begin_stop("received " + signal_name(signo));
    } else {
      spdlog::warn("received {} again: killing everything", signal_name(signo));
      force_kill();
    }
  }
  reap();
}

// Restarts that are due, and SIGKILL for services past their stop grace period.
void Supervisor::fire_timers(Clock::time_point now) {
  for (auto& r : rt_) {
    if (r.state == State::Restarting && now >= r.restart_at) {
      if (stopping_) r.state = State::Stopped;
      else spawn(r);
    }
    if (r.state == State::Stopping && !r.killed && now >= r.kill_at) {
      spdlog::warn("{}: did not stop within {} ms; sending SIGKILL", r.svc->name, grace(r).count());
      r.child.signal_group(SIGKILL);
      r.killed = true;
    }
  }
}

// A CLI killed (second Ctrl-C, grace over) before its --rm removed the container leaves the
// container running: remove every one started, by name, before the orphans (conmon) go.
void Supervisor::remove_containers() {
  if (opt_.engine == Engine::Native || containers_.empty()) return;
  proc::Options o;
  o.argv = remove_argv(opt_.engine, containers_);
  o.search_path = true;
  o.env["PATH"] = path_;  // the CLI the services ran
  o.out = o.err = proc::Stream::null();
  o.group = proc::Group::own_group;
  try {
    const auto res = proc::run(o, std::chrono::seconds(60), milliseconds(0));
    if (res.timed_out || res.exit.code() != 0)
      spdlog::warn("{} rm -f of this run's containers: {}", engine_program(opt_.engine),
                   res.timed_out ? std::string("timed out") : exit_description(res.exit));
  } catch (const proc::SpawnError& e) {
    spdlog::warn("{} rm -f: {}", engine_program(opt_.engine), e.what());
  }
}

// Orphans reparented to us (a subreaper) that escaped their process group: kill and reap them.
void kill_orphans() {
  if (DIR* d = ::opendir("/proc")) {
    const pid_t me = ::getpid();
    std::vector<pid_t> orphans;
    while (dirent* e = ::readdir(d)) {
      if (!std::isdigit(static_cast<unsigned char>(e->d_name[0]))) continue;
      const auto st = read_proc_stat(e->d_name);
      if (st && st->ppid == me) orphans.push_back(static_cast<pid_t>(std::stol(e->d_name)));
    }
    ::closedir(d);
    for (pid_t p : orphans) {
      spdlog::warn("killing left-over process {}", p);
      ::kill(p, SIGKILL);
    }
  }
  while (::waitpid(-1, nullptr, WNOHANG) > 0) {
  }
}

int Supervisor::run() {
  SignalScope sig;
  ::prctl(PR_SET_CHILD_SUBREAPER, 1);
  const auto launched = std::chrono::system_clock::now();

  if (opt_.engine != Engine::Native) start_events();
  start_ready();
  std::optional<Clock::time_point> drain_deadline;
  for (;;) {
    write_state();
    if (std::all_of(rt_.begin(), rt_.end(), [](const Runtime& r) { return is_final(r.state); })) {
      // Give the pipes a moment to deliver what the last processes wrote, then leave.
      if (streams_.empty()) break;
      if (!drain_deadline) drain_deadline = Clock::now() + milliseconds(1000);
      if (Clock::now() >= *drain_deadline) break;
    }
    poll_once(sig.fd(), next_timeout_ms(drain_deadline));
    fire_timers(Clock::now());
    start_ready();
    advance_stop();
  }
  streams_.clear();
  if (events_.running()) events_.terminate(milliseconds(1000));
  remove_containers();
  kill_orphans();
  ::prctl(PR_SET_CHILD_SUBREAPER, 0);

  if (opt_.clean_shm) {
    const int removed = clean_shm(launched);
    if (removed > 0) spdlog::info("removed {} unused Fast DDS shared-memory file(s)", removed);
  }
  if (exit_with_code_) {
    spdlog::info("exit code {} (from '{}')", *exit_with_code_, exit_with_);
    return *exit_with_code_;
  }
  if (bad_input_) {
    spdlog::error("a service refused its input; exit code 2");
    return to_int(ExitCode::bad_input);
  }
  if (failure_) spdlog::error("a service failed; exit code 1");
  return to_int(failure_ ? ExitCode::failure : ExitCode::ok);
}

}  // namespace

// ---------------------------------------------------------------------------- public API

std::filesystem::path state_file_path(const std::string& project) {
  const char* xdg = std::getenv("XDG_RUNTIME_DIR");
  std::filesystem::path dir = "/tmp";
  std::error_code ec;
  if (xdg != nullptr && *xdg != '\0' && std::filesystem::is_directory(xdg, ec)) dir = xdg;
  return dir / ("tsmpc-launch-" + project + ".json");
}

// The state file (write_state) as JSON; nullopt when it does not exist, a discarded value when
// it cannot be parsed (stale or partial).
static std::optional<nlohmann::json> read_state(const std::filesystem::path& state_file) {
  std::ifstream f(state_file);
  if (!f) return std::nullopt;
  return nlohmann::json::parse(f, nullptr, /*allow_exceptions=*/false);
}

int run_up(const Project& project, const UpOptions& options) {
  if (!options.state_file.empty()) {
    if (const auto s = read_state(options.state_file); s && s->is_object()) {
      const auto pid = s->value("launcher_pid", pid_t{0});
      if (pid_alive(pid, s->value("launcher_start", 0ull)) && pid != ::getpid()) {
        spdlog::error("project '{}' is already running (launcher pid {}, state file {}); "
                      "use another --project-name", options.project, pid, options.state_file.string());
        return to_int(ExitCode::bad_input);
      }
    }  // absent, stale or partial: overwritten
  }
  Supervisor sup(project, options);
  return sup.run();
}

int run_ps(const std::filesystem::path& state_file, std::FILE* out) {
  const auto state = read_state(state_file);
  if (!state) {
    std::fprintf(out, "%-7s %8s %-12s %8s %8s\n", "SERVICE", "PID", "STATE", "RESTARTS", "UPTIME");
    std::fflush(out);
    spdlog::info("nothing runs: no state file {}", state_file.string());
    return to_int(ExitCode::ok);
  }
  if (!state->is_object() || !state->contains("services") || !(*state)["services"].is_array()) {
    spdlog::error("cannot read state file {}: not a tsmpc-launch state (JSON object with services)",
                  state_file.string());
    return to_int(ExitCode::bad_input);
  }
  const nlohmann::json& s = *state;
  const auto lpid = s.value("launcher_pid", pid_t{0});
  const bool launcher_alive = pid_alive(lpid, s.value("launcher_start", 0ull));
  std::size_t w = 7;
  for (const auto& e : s["services"]) w = std::max(w, e.value("name", std::string()).size());
  std::fprintf(out, "%-*s %8s %-12s %8s %8s\n", static_cast<int>(w), "SERVICE", "PID", "STATE",
               "RESTARTS", "UPTIME");
  const double now = wall_seconds();
  for (const auto& e : s["services"]) {
    const auto pid = e.value("pid", pid_t{0});
    std::string st = e.value("state", std::string("?"));
    const bool live = st == "running" || st == "stopping";
    std::string uptime = "-";
    if (live) {
      if (!launcher_alive || !pid_alive(pid, e.value("start_ticks", 0ull)))
        st = "gone";
      else
        uptime = format_duration(now - e.value("started_at", now));
    } else if (st == "exited" || st == "stopped") {
      st += "(" + std::to_string(e.value("exit_code", -1)) + ")";
    }
    const std::string pid_s = live && pid > 0 ? std::to_string(pid) : "-";
    std::fprintf(out, "%-*s %8s %-12s %8d %8s\n", static_cast<int>(w), e.value("name", std::string()).c_str(),
                 pid_s.c_str(), st.c_str(), e.value("restarts", 0), uptime.c_str());
  }
  std::fflush(out);
  if (!launcher_alive)
    spdlog::warn("launcher pid {} is not running: stale state file {}", lpid, state_file.string());
  return to_int(ExitCode::ok);
}

int clean_shm(std::chrono::system_clock::time_point since, const std::filesystem::path& shm_dir) {
  // 1. Fast DDS's own cleaner, when installed (fastdds-tools): removes unused segments.
  const char* path = std::getenv("PATH");
  const std::string fastdds = proc::find_in_path("fastdds", path ? path : "/usr/bin:/bin").string();
  if (!fastdds.empty() && shm_dir == "/dev/shm") {
    proc::Options o;
    o.argv = {fastdds, "shm", "clean"};
    o.out = o.err = proc::Stream::null();
    o.group = proc::Group::own_group;
    try {
      proc::run(o, std::chrono::seconds(15), milliseconds(0));  // a hung cleaner is killed
    } catch (const proc::SpawnError& e) {
      spdlog::debug("fastdds shm clean: {}", e.what());
    }
  }

  // 2. Native pass: our children's files (changed since we started) that nobody holds.
  const int removed = tsmpc::dds::shm::remove_unheld(tsmpc::dds::shm::files_since(since, shm_dir));
  if (removed > 0) spdlog::debug("removed {} unheld shared-memory files", removed);
  return removed;
}

}  // namespace tsmpc::launch
