// tsmpc-impair: delay, jitter, loss and reordering of the packets an NFQUEUE rule hands it, and a
// probe that measures what a link really does.
//   tsmpc-impair run --queue N [--delay-ms D] [--jitter F] [--jitter-dist uniform|normal]
//                    [--loss PCT] [--fifo] [--seed S] [--max-held M]
//                    [--rt-priority P] [--daemon --pid-file FILE --log FILE] [--stats FILE]
//     Holds each queued packet until its due time (D (1 + j), j uniform in [-F, F] or normal with
//     sigma F) and accepts it then, or drops it (probability PCT %). Reordering follows from the
//     jitter unless --fifo. On SIGINT/SIGTERM it accepts what it still holds and prints (and
//     writes to --stats) what it did. --daemon returns once the queue is bound. --rt-priority P
//     runs it SCHED_FIFO at P: on a loaded machine a normal thread wakes late and every late
//     wake-up adds to the delay it applies.
//   tsmpc-impair probe --to ADDR [--port P] [--from-netns NS] [--to-netns NS] [--count N]
//                      [--interval-ms I] [--wait-ms W] [--size B]
//     Sends N timestamped UDP datagrams from namespace --from-netns to ADDR:P in --to-netns, one
//     every I ms, and reports the one-way delay distribution and the loss rate (with its Wilson
//     95 % interval). Both sockets are this process's, so one monotonic clock times both ends.
// Output: one "name value" line per figure. Exit codes: 0 done, 1 usage, 2 system error.
#include <CLI/CLI.hpp>
#include <arpa/inet.h>
#include <fcntl.h>
#include <linux/netfilter.h>
#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <sys/resource.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

extern "C" {
#include <libnetfilter_queue/libnetfilter_queue.h>
}

#include "proc/exit_code.hpp"
#include "netimpair/netimpair.hpp"

namespace ni = tsmpc::netimpair;

namespace {

struct Failure {
  int code;  // the exit code (proc/exit_code.hpp)
  std::string message;
};
constexpr int kBadInput = tsmpc::to_int(tsmpc::ExitCode::bad_input);
constexpr int kFailure = tsmpc::to_int(tsmpc::ExitCode::failure);

int64_t mono_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1000000000 + ts.tv_nsec;
}
timespec to_timespec(int64_t ns) { return {static_cast<time_t>(ns / 1000000000), static_cast<long>(ns % 1000000000)}; }
std::string sys_error(const std::string& what) { return what + ": " + std::strerror(errno); }

// A file descriptor, closed at scope end.
class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
  Fd& operator=(Fd&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }

 private:
  int fd_;
};

// SIGINT and SIGTERM as a readable descriptor.
Fd stop_signals() {
  sigset_t s;
  sigemptyset(&s);
  sigaddset(&s, SIGINT);
  sigaddset(&s, SIGTERM);
  ::sigprocmask(SIG_BLOCK, &s, nullptr);
  Fd fd(::signalfd(-1, &s, SFD_CLOEXEC | SFD_NONBLOCK));
  if (fd.get() < 0) throw Failure{kFailure, sys_error("signalfd")};
  return fd;
}

// Runs `fn` with the calling thread in network namespace `name` (/run/netns/<name>); "" = here.
template <class F>
auto in_netns(const std::string& name, F fn) {
  if (name.empty()) return fn();
  Fd self(::open("/proc/self/ns/net", O_RDONLY | O_CLOEXEC));
  Fd target(::open(("/run/netns/" + name).c_str(), O_RDONLY | O_CLOEXEC));
  if (target.get() < 0) throw Failure{kFailure, sys_error("network namespace '" + name + "'")};
  if (self.get() < 0 || ::setns(target.get(), CLONE_NEWNET) != 0)
    throw Failure{kFailure, sys_error("entering network namespace '" + name + "' (needs root)")};
  auto r = fn();
  if (::setns(self.get(), CLONE_NEWNET) != 0) throw Failure{kFailure, sys_error("returning from namespace '" + name + "'")};
  return r;
}

using Report = std::vector<std::pair<std::string, std::string>>;
template <class T>
void put(Report& r, const std::string& k, T v) {
  std::ostringstream o;
  o << v;
  r.emplace_back(k, o.str());
}
void put_ms(Report& r, const std::string& prefix, const ni::Summary& s) {
  put(r, prefix + "_n", s.n);
  for (const auto& [k, v] : {std::pair{"mean", s.mean}, {"min", s.min}, {"p50", s.p50}, {"p99", s.p99}, {"max", s.max}}) {
    char b[32];
    std::snprintf(b, sizeof b, "%.4f", v);
    r.emplace_back(prefix + "_" + k, b);
  }
}
std::string text(const Report& r) {
  std::string s;
  for (const auto& [k, v] : r) s += k + " " + v + "\n";
  return s;
}

// ---- run: the queue reader ----

struct QueueState {
  ni::Scheduler sched;
  ni::HoldQueue held;
  nfq_q_handle* qh = nullptr;
  ni::Histogram hold_ms{0.001, 2000000};  // 1 us bins to 2 s
  uint64_t packets = 0, dropped = 0, delayed = 0, reordered = 0, flushed = 0, enobufs = 0, verdict_errors = 0;
  uint64_t released_max_seq = 0;
  bool released_any = false;
};

int on_packet(nfq_q_handle*, nfgenmsg*, nfq_data* nfa, void* data) {
  auto& st = *static_cast<QueueState*>(data);
  const nfqnl_msg_packet_hdr* ph = nfq_get_msg_packet_hdr(nfa);
  if (!ph) return 0;
  const uint32_t id = ntohl(ph->packet_id);
  const int64_t now = mono_ns();
  ++st.packets;
  if (auto due = st.sched.admit(now)) {
    st.held.push(id, now, *due);
  } else {
    ++st.dropped;
    if (nfq_set_verdict(st.qh, id, NF_DROP, 0, nullptr) < 0) ++st.verdict_errors;
  }
  return 0;
}

void release(QueueState& st, const std::vector<ni::HoldQueue::Released>& out, int64_t now, bool flush) {
  for (const auto& p : out) {
    if (nfq_set_verdict(st.qh, p.id, NF_ACCEPT, 0, nullptr) < 0) ++st.verdict_errors;
    if (flush) {
      ++st.flushed;
      continue;
    }
    ++st.delayed;
    st.hold_ms.add(static_cast<double>(now - p.arrived_ns) * 1e-6);
    if (st.released_any && p.seq < st.released_max_seq) ++st.reordered;
    if (!st.released_any || p.seq > st.released_max_seq) st.released_max_seq = p.seq;
    st.released_any = true;
  }
}

// The kernel's counters of queue `q` in this namespace: packets dropped for a full queue and
// for failed deliveries to this reader.
std::pair<uint64_t, uint64_t> kernel_drops(unsigned q) {
  std::ifstream f("/proc/net/netfilter/nfnetlink_queue");
  unsigned num = 0;
  uint64_t portid = 0, total = 0, mode = 0, range = 0, qd = 0, ud = 0, seq = 0, one = 0;
  while (f >> num >> portid >> total >> mode >> range >> qd >> ud >> seq >> one)
    if (num == q) return {qd, ud};
  return {0, 0};
}

struct RunOptions {
  unsigned queue = 0;
  ni::ImpairConfig cfg;
  std::string dist = "uniform";
  unsigned max_held = 8192;
  int rt_priority = 0;
  bool daemon = false;
  std::string pid_file, log, stats;
};

void daemonize(const RunOptions& o) {
  Fd log(::open(o.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (log.get() < 0) throw Failure{kFailure, sys_error("--log " + o.log)};
  const pid_t pid = ::fork();
  if (pid < 0) throw Failure{kFailure, sys_error("fork")};
  if (pid > 0) {
    const std::string tmp = o.pid_file + ".tmp";
    std::ofstream(tmp) << pid << "\n";
    if (::rename(tmp.c_str(), o.pid_file.c_str()) != 0) {
      ::kill(pid, SIGTERM);
      throw Failure{kFailure, sys_error("--pid-file " + o.pid_file)};
    }
    std::_Exit(0);
  }
  ::setsid();
  ::dup2(log.get(), STDOUT_FILENO);
  ::dup2(log.get(), STDERR_FILENO);
  Fd null(::open("/dev/null", O_RDONLY));
  ::dup2(null.get(), STDIN_FILENO);
}

// The run's counters and the hold-time summary, on stdout and in --stats.
void report_run(const QueueState& st, const RunOptions& o, uint64_t kernel_queue_dropped, uint64_t kernel_user_dropped) {
  Report r;
  put(r, "packets", st.packets);
  put(r, "dropped", st.dropped);
  put(r, "delayed", st.delayed);
  put(r, "reordered", st.reordered);
  put(r, "flushed", st.flushed);
  put(r, "clipped", st.sched.clipped());
  put(r, "kernel_queue_dropped", kernel_queue_dropped);
  put(r, "kernel_user_dropped", kernel_user_dropped);
  put(r, "enobufs", st.enobufs);
  put(r, "verdict_errors", st.verdict_errors);
  put(r, "dropped_pct", st.packets ? 100.0 * static_cast<double>(st.dropped) / static_cast<double>(st.packets) : 0.0);
  ni::Summary s{.n = st.hold_ms.count()};
  if (s.n) {
    s.mean = st.hold_ms.mean();
    s.min = st.hold_ms.min();
    s.max = st.hold_ms.max();
    s.p50 = st.hold_ms.quantile(0.5);
    s.p99 = st.hold_ms.quantile(0.99);
  }
  put_ms(r, "hold_ms", s);
  std::fputs(text(r).c_str(), stdout);
  std::fflush(stdout);
  if (!o.stats.empty()) {
    std::ofstream f(o.stats);
    f << text(r);
    if (!f) throw Failure{kFailure, "--stats " + o.stats + ": cannot write"};
  }
}

// Until SIGINT/SIGTERM: the queue's packets in, the due ones released.
void serve(nfq_handle* h, int fd, const Fd& sig, QueueState& st) {
  std::vector<char> buf(1 << 16);
  for (;;) {
    pollfd p[2] = {{fd, POLLIN, 0}, {sig.get(), POLLIN, 0}};
    const auto due = st.held.next_due();
    timespec wait{};
    if (due) wait = to_timespec(std::max<int64_t>(0, *due - mono_ns()));
    if (::ppoll(p, 2, due ? &wait : nullptr, nullptr) < 0 && errno != EINTR) throw Failure{kFailure, sys_error("ppoll")};
    if (p[1].revents & POLLIN) return;
    if (p[0].revents & POLLIN) {
      for (;;) {
        const ssize_t n = ::recv(fd, buf.data(), buf.size(), 0);
        if (n < 0) {
          if (errno == ENOBUFS) {  // the socket overflowed: those packets were never seen
            ++st.enobufs;
            continue;
          }
          if (errno == EAGAIN || errno == EINTR) break;
          throw Failure{kFailure, sys_error("recv from the queue")};
        }
        nfq_handle_packet(h, buf.data(), static_cast<int>(n));
      }
    }
    const int64_t now = mono_ns();
    release(st, st.held.pop_due(now), now, false);
  }
}

int run(RunOptions o) {
  o.cfg.dist = o.dist == "normal" ? ni::Jitter::normal : ni::Jitter::uniform;
  if (auto why = ni::invalid(o.cfg)) throw Failure{kBadInput, *why};
  if (o.daemon && (o.pid_file.empty() || o.log.empty())) throw Failure{kBadInput, "--daemon needs --pid-file and --log"};
  QueueState st{.sched = ni::Scheduler(o.cfg), .held = {}};
  nfq_handle* h = nfq_open();
  if (!h) throw Failure{kFailure, sys_error("nfq_open (needs root or CAP_NET_ADMIN)")};
  std::unique_ptr<nfq_handle, int (*)(nfq_handle*)> handle(h, nfq_close);
  st.qh = nfq_create_queue(h, static_cast<uint16_t>(o.queue), on_packet, &st);
  if (!st.qh) throw Failure{kFailure, sys_error("--queue " + std::to_string(o.queue) + ": cannot bind (another reader holds it?)")};
  std::unique_ptr<nfq_q_handle, int (*)(nfq_q_handle*)> queue(st.qh, nfq_destroy_queue);
  if (nfq_set_mode(st.qh, NFQNL_COPY_META, 0) < 0) throw Failure{kFailure, sys_error("nfq_set_mode")};
  if (nfq_set_queue_maxlen(st.qh, o.max_held) < 0) throw Failure{kFailure, sys_error("--max-held")};
  nfnl_rcvbufsiz(nfq_nfnlh(h), 8u << 20);
  const int fd = nfq_fd(h);
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  ::prctl(PR_SET_TIMERSLACK, 1UL);  // wake at the due time, not up to 50 us later
  if (o.rt_priority > 0) {
    const sched_param sp{.sched_priority = o.rt_priority};
    if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0) throw Failure{kFailure, sys_error("--rt-priority (SCHED_FIFO)")};
  }
  Fd sig = stop_signals();
  if (o.daemon) daemonize(o);
  std::printf("ready queue %u delay_ms %g jitter %g dist %s loss_pct %g seed %llu fifo %d\n", o.queue, o.cfg.delay_ms,
              o.cfg.jitter, o.dist.c_str(), o.cfg.loss_pct, static_cast<unsigned long long>(o.cfg.seed), o.cfg.fifo ? 1 : 0);
  std::fflush(stdout);
  serve(h, fd, sig, st);
  const auto [kq, ku] = kernel_drops(o.queue);
  release(st, st.held.pop_all(), mono_ns(), true);
  report_run(st, o, kq, ku);
  return 0;
}

// ---- probe: timestamped datagrams across a link ----

struct ProbeOptions {
  std::string from_ns, to_ns, to;
  unsigned port = 47999, count = 1000, size = 64;
  double interval_ms = 2, wait_ms = 1000;
};

constexpr uint64_t kMagic = 0x74736d7063707262ull;  // "tsmpcprb"
struct Datagram {
  uint64_t magic, seq;
  int64_t sent_ns;
};

Fd udp_socket() {
  Fd s(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (s.get() < 0) throw Failure{kFailure, sys_error("socket")};
  return s;
}

// What the receiving end saw of the probe's datagrams.
struct ProbeReceipts {
  std::vector<double> delay_ms;
  std::vector<bool> seen;
  uint64_t received = 0, duplicates = 0, reordered = 0, max_seq = 0;
  bool any = false;

  explicit ProbeReceipts(unsigned count) : seen(count, false) {}
  // Every datagram waiting on rx (pkt: a buffer of the datagrams' size).
  void drain(const Fd& rx, std::vector<char>& pkt, unsigned count) {
    Datagram d{};
    for (;;) {
      const ssize_t n = ::recv(rx.get(), pkt.data(), pkt.size(), MSG_DONTWAIT);
      if (n < 0) return;
      const int64_t now = mono_ns();
      if (static_cast<std::size_t>(n) < sizeof d) continue;
      std::memcpy(&d, pkt.data(), sizeof d);
      if (d.magic != kMagic || d.seq >= count) continue;
      if (seen[d.seq]) {
        ++duplicates;
        continue;
      }
      seen[d.seq] = true;
      ++received;
      delay_ms.push_back(static_cast<double>(now - d.sent_ns) * 1e-6);
      if (any && d.seq < max_seq) ++reordered;
      if (!any || d.seq > max_seq) max_seq = d.seq;
      any = true;
    }
  }
};

void check(const ProbeOptions& o, sockaddr_in& dst) {
  dst.sin_family = AF_INET;
  dst.sin_port = htons(static_cast<uint16_t>(o.port));
  if (::inet_pton(AF_INET, o.to.c_str(), &dst.sin_addr) != 1) throw Failure{kBadInput, "--to '" + o.to + "' is not an IPv4 address"};
  if (o.count == 0) throw Failure{kBadInput, "--count must be > 0"};
  if (o.port == 0 || o.port > 65535) throw Failure{kBadInput, "--port must be in 1..65535"};
  if (o.size < sizeof(Datagram) || o.size > 1400) throw Failure{kBadInput, "--size must be in 24..1400 bytes"};
  if (!(std::isfinite(o.interval_ms) && o.interval_ms > 0)) throw Failure{kBadInput, "--interval-ms must be > 0"};
  if (!(std::isfinite(o.wait_ms) && o.wait_ms >= 0)) throw Failure{kBadInput, "--wait-ms must be >= 0"};
}

void report_probe(const ProbeOptions& o, const ProbeReceipts& rc, uint64_t send_errors) {
  const uint64_t lost = o.count - rc.received;
  const auto ci = ni::wilson95(lost, o.count);
  Report r;
  put(r, "sent", o.count);
  put(r, "send_errors", send_errors);
  put(r, "received", rc.received);
  put(r, "lost", lost);
  char b[3][32];
  std::snprintf(b[0], sizeof b[0], "%.4f", 100.0 * static_cast<double>(lost) / o.count);
  std::snprintf(b[1], sizeof b[1], "%.4f", 100.0 * ci.lo);
  std::snprintf(b[2], sizeof b[2], "%.4f", 100.0 * ci.hi);
  put(r, "loss_pct", b[0]);
  put(r, "loss_pct_lo95", b[1]);
  put(r, "loss_pct_hi95", b[2]);
  put(r, "duplicates", rc.duplicates);
  put(r, "reordered", rc.reordered);
  put_ms(r, "delay_ms", ni::summarize(rc.delay_ms));
  std::fputs(text(r).c_str(), stdout);
}

int probe(const ProbeOptions& o) {
  sockaddr_in dst{};
  check(o, dst);
  Fd rx = in_netns(o.to_ns, [&] {
    Fd s = udp_socket();
    if (::bind(s.get(), reinterpret_cast<const sockaddr*>(&dst), sizeof dst) != 0)
      throw Failure{kFailure, sys_error("binding " + o.to + ":" + std::to_string(o.port) + " in '" + o.to_ns + "'")};
    return s;
  });
  Fd tx = in_netns(o.from_ns, [] { return udp_socket(); });
  ::prctl(PR_SET_TIMERSLACK, 1UL);

  ProbeReceipts rc(o.count);
  uint64_t send_errors = 0;
  std::vector<char> pkt(o.size, 0);
  const int64_t interval = std::llround(o.interval_ms * 1e6), t0 = mono_ns();
  int64_t last_send = t0;
  unsigned next = 0;
  for (;;) {
    const int64_t now = mono_ns();
    if (next < o.count && now >= t0 + static_cast<int64_t>(next) * interval) {
      const Datagram d{kMagic, next, now};
      std::memcpy(pkt.data(), &d, sizeof d);
      if (::sendto(tx.get(), pkt.data(), pkt.size(), 0, reinterpret_cast<const sockaddr*>(&dst), sizeof dst) < 0)
        ++send_errors;
      last_send = now;
      ++next;
      continue;
    }
    if (next == o.count && (rc.received == o.count || now >= last_send + std::llround(o.wait_ms * 1e6))) break;
    const int64_t until = next < o.count ? t0 + static_cast<int64_t>(next) * interval : last_send + std::llround(o.wait_ms * 1e6);
    pollfd p{rx.get(), POLLIN, 0};
    const timespec w = to_timespec(std::max<int64_t>(0, until - now));
    ::ppoll(&p, 1, &w, nullptr);
    rc.drain(rx, pkt, o.count);
  }
  report_probe(o, rc, send_errors);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tsmpc-impair: delay, jitter and loss on an NFQUEUE, and a UDP probe of a link"};
  app.require_subcommand(1);
  RunOptions ro;
  auto* run_cmd = app.add_subcommand("run", "impair the packets of an NFQUEUE");
  run_cmd->add_option("--queue", ro.queue, "NFQUEUE number")->required()->check(CLI::Range(0, 65535));
  run_cmd->add_option("--delay-ms", ro.cfg.delay_ms, "mean hold [ms]");
  run_cmd->add_option("--jitter", ro.cfg.jitter, "spread as a fraction of the delay (uniform half-width, normal sigma)");
  run_cmd->add_option("--jitter-dist", ro.dist, "uniform or normal")->check(CLI::IsMember({"uniform", "normal"}));
  run_cmd->add_option("--loss", ro.cfg.loss_pct, "packets dropped [%]");
  run_cmd->add_flag("--fifo", ro.cfg.fifo, "keep arrival order");
  run_cmd->add_option("--seed", ro.cfg.seed, "seed of the drop and delay draws");
  run_cmd->add_option("--max-held", ro.max_held, "kernel queue length (packets beyond it are dropped, counted)")
      ->check(CLI::Range(1u, 1u << 20));
  run_cmd->add_option("--rt-priority", ro.rt_priority, "SCHED_FIFO priority (0: the normal scheduler)")
      ->check(CLI::Range(0, 99));
  run_cmd->add_flag("--daemon", ro.daemon, "return once the queue is bound");
  run_cmd->add_option("--pid-file", ro.pid_file, "with --daemon: where its pid goes");
  run_cmd->add_option("--log", ro.log, "with --daemon: its output");
  run_cmd->add_option("--stats", ro.stats, "also write the figures here on exit");
  ProbeOptions po;
  auto* probe_cmd = app.add_subcommand("probe", "measure one-way delay and loss of a link with UDP datagrams");
  probe_cmd->add_option("--to", po.to, "receiver's IPv4 address")->required();
  probe_cmd->add_option("--port", po.port, "receiver's UDP port");
  probe_cmd->add_option("--from-netns", po.from_ns, "sender's network namespace (default: this one)");
  probe_cmd->add_option("--to-netns", po.to_ns, "receiver's network namespace (default: this one)");
  probe_cmd->add_option("--count", po.count, "datagrams");
  probe_cmd->add_option("--interval-ms", po.interval_ms, "between datagrams [ms]");
  probe_cmd->add_option("--wait-ms", po.wait_ms, "for stragglers after the last one [ms]");
  probe_cmd->add_option("--size", po.size, "datagram bytes");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }
  try {
    return *run_cmd ? run(ro) : probe(po);
  } catch (const Failure& f) {
    std::cerr << "tsmpc-impair: " << f.message << "\n";
    return f.code;
  } catch (const std::exception& e) {
    std::cerr << "tsmpc-impair: " << e.what() << "\n";
    return kFailure;
  }
}
