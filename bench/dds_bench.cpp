// dds_bench: the 8 real processes (lockstep, domain 232) against the in-process loop
// (control::run_closed_loop) of the same scenario, in the same run.
//
// - Throughput: the plant's own stop report (steps/s) and, as seen by the bench participant, the
//   time from the first plant_state reception to the stop event.
// - Per-hop latency from SampleInfo: a passive (best-effort) bench subscriber on every loop topic
//   records source_timestamp (writer's clock) and reception_timestamp (bench's clock; same host,
//   same clock). Hops: state(k) -> membership(k), state(k) -> slowest local_control(k),
//   last input of step k -> command(k), command(k) -> state(k+1); sensor-to-actuator =
//   state(k) publication -> command(k) reception; plus each topic's delivery (reception - source).
//
// - Cost per step of each process, from /proc between the plant's start and stop events: CPU
//   time (utime + stime, every thread) and context switches (voluntary + involuntary, summed
//   over /proc/PID/task/*): steadier than throughput on a shared machine, and what a change to
//   the QoS or the dispatch actually moves.
//
// - Realtime (--period S): the same runs at a wall-clock period S (the scenario's Ts must be S,
//   e.g. deploy/config/paper-step-4ms.yaml for 0.004); the plant's missed periods and late
//   commands are added to the table, and the hops show where a late step lost its time.
//
// Usage: dds_bench [--steps N] [--runs N] [--domain D] [--system FILE] [--period S] [--keep]
//        (binaries: dds_bench's directory)
// Throughput is measured in --runs runs (default 3) without the bench's loop readers (median
// reported), then once with them for the latencies.
// Never a test: it prints a table. Every child is terminated and reaped; `fastdds shm clean` at
// the end.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/topics.hpp>

#include "control/closed_loop.hpp"
#include "deploy/deployment.hpp"
#include "control/config.hpp"
#include "proc/process.hpp"

namespace fs = std::filesystem;
namespace tdds = tsmpc::dds;
namespace proc = tsmpc::proc;
namespace msg = tsmpc::msg;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

struct Child {
  std::string name;
  proc::Child proc;
};

proc::Child spawn(const std::vector<std::string>& argv, const std::string& log) {
  proc::Options o;
  o.argv = argv;
  o.search_path = true;
  o.out = proc::Stream::file(log);
  o.err = proc::Stream::to_stdout();
  return proc::Child::spawn(o);
}

// Reaps what has exited; true when every child has.
bool reap(std::vector<Child>& cs) {
  bool all = true;
  for (auto& c : cs)
    if (!c.proc.try_wait()) all = false;
  return all;
}

void reap_until(std::vector<Child>& cs, std::chrono::milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  for (auto& c : cs)
    c.proc.wait(std::max(std::chrono::milliseconds(0), std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now())));
}

// SIGTERM, then SIGKILL; every child reaped.
void stop_all(std::vector<Child>& cs) {
  for (auto& c : cs) c.proc.signal(SIGTERM);
  reap_until(cs, std::chrono::milliseconds(5000));
  for (auto& c : cs) c.proc.signal(SIGKILL);
  for (auto& c : cs) c.proc.wait();
}

std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

int64_t ns(const eprosima::fastrtps::rtps::Time_t& t) { return t.to_ns(); }
int64_t now_realtime_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

// CPU seconds and context switches of one process so far (every thread); zeros once it is gone.
struct ProcCost {
  double cpu_s = 0;
  double ctx = 0;
};
ProcCost proc_cost(pid_t pid) {
  ProcCost c;
  const std::string base = "/proc/" + std::to_string(pid);
  {
    std::ifstream in(base + "/stat");
    std::string line;
    if (!std::getline(in, line)) return c;
    const auto rp = line.rfind(')');  // comm may hold spaces
    if (rp == std::string::npos) return c;
    std::istringstream rest(line.substr(rp + 2));
    std::string f;
    unsigned long long utime = 0, stime = 0;
    for (int i = 3; i <= 15 && rest >> f; ++i) {  // fields 14 and 15: utime, stime (clock ticks)
      if (i == 14) utime = std::stoull(f);
      if (i == 15) stime = std::stoull(f);
    }
    c.cpu_s = double(utime + stime) / double(::sysconf(_SC_CLK_TCK));
  }
  std::error_code ec;
  for (const auto& t : fs::directory_iterator(base + "/task", ec)) {
    std::ifstream in(t.path() / "status");
    std::string key;
    double v = 0;
    std::string line;
    while (std::getline(in, line)) {
      std::istringstream ls(line);
      if (ls >> key >> v && (key == "voluntary_ctxt_switches:" || key == "nonvoluntary_ctxt_switches:")) c.ctx += v;
    }
  }
  return c;
}

// The machine's steal time so far (all CPUs, s): time the hypervisor ran something else while a
// vCPU of ours had work. A realtime run's misses are read against it (docs/performance.md).
double steal_s() {
  std::ifstream in("/proc/stat");
  std::string cpu;
  unsigned long long v[8] = {};
  in >> cpu;
  for (auto& x : v) in >> x;
  return double(v[7]) / double(::sysconf(_SC_CLK_TCK));
}

struct Stamp {
  int64_t src = 0, recv = 0;  // ns, system clock; 0 = not seen
  bool seen() const { return src != 0; }
};
struct StepStamps {
  Stamp state, mem, cmd;
  std::vector<Stamp> local;  // one per region
};

struct Stats {
  std::size_t n = 0;
  double median = NAN, p90 = NAN, p99 = NAN, max = NAN;
};
Stats stats(std::vector<double> v) {
  Stats s;
  s.n = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, static_cast<std::size_t>(std::floor(p * double(v.size() - 1) + 0.5)))]; };
  s.median = q(0.5);
  s.p90 = q(0.9);
  s.p99 = q(0.99);
  s.max = v.back();
  return s;
}

fdds::DataReaderQos passive(fdds::DataReaderQos q) {
  // Best effort: the bench never acknowledges, so it cannot hold back a KEEP_ALL writer.
  q.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
  q.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  q.resource_limits().max_samples = -1;  // unlimited (keyed local_control: 256 instances)
  q.resource_limits().max_samples_per_instance = 100000;
  q.resource_limits().allocated_samples = 4096;
  // No liveliness requirement: with a finite lease Fast DDS re-arms a timer on the event thread
  // for every sample received (docs/performance.md), an observer cost the services do not have
  // to share. An infinite requested lease is compatible with every offered one.
  q.liveliness().lease_duration = eprosima::fastrtps::c_TimeInfinite;
  return q;
}

std::string field_after(const std::string& text, const std::string& key) {
  const auto p = text.find("\"" + key + "\":");
  if (p == std::string::npos) return "";
  auto b = p + key.size() + 3;
  auto e = text.find_first_of(",}", b);
  return text.substr(b, e - b);
}

// One run of the loop processes (V + 4: plant, estimator, V workers, blender, recorder). observe: the bench's own best-effort readers on every loop topic
// (latency); without them the bench reads only the run events (throughput without the
// observer's ~7 extra deliveries per step).
struct RunResult {
  int rc = 0;
  double plant_steps_per_s = NAN, plant_wall = NAN;
  long missed = -1, late = -1, degraded = -1;  // the plant's stop report (realtime)
  double steal_pct = NAN;  // steal time between the start and stop events, % of all CPUs
  int64_t first_state_ns = 0, stop_ns = 0;
  uint64_t n_samples = 0, recv_fallback = 0;
  std::vector<StepStamps> st;
  // Per process (children order): cost between the plant's start and stop events.
  std::vector<std::string> names;
  std::vector<ProcCost> cost;
};

RunResult run_system(const fs::path& bin, const fs::path& dir, const std::string& system, int steps, int domain,
                     double period_s, bool observe, const std::string& tag) {
  RunResult res;
  const tsmpc::deploy::Deployment dep(tsmpc::control::load_system_config(system).model->nv());
  res.st.assign(static_cast<std::size_t>(steps) + 1, StepStamps{{}, {}, {}, std::vector<Stamp>(static_cast<std::size_t>(dep.regions()))});
  auto& st = res.st;
  int& rc = res.rc;
  double& plant_steps_per_s = res.plant_steps_per_s;
  double& plant_wall = res.plant_wall;
  int64_t& first_state_ns = res.first_state_ns;
  int64_t& stop_ns = res.stop_ns;
  uint64_t& n_samples = res.n_samples;
  uint64_t& recv_fallback = res.recv_fallback;
  std::vector<Child> children;
  bool stopped = false;
  try {
    auto part = tdds::Participant::create(domain, "dds_bench");  // an extra participant id (qos.hpp)
    const auto mode = period_s > 0 ? tdds::Mode::realtime : tdds::Mode::lockstep;
    const auto period = std::chrono::duration_cast<tdds::Period>(std::chrono::duration<double>(period_s));
    std::optional<tdds::Reader<msg::PlantState>> states;
    std::optional<tdds::Reader<msg::Membership>> mems;
    std::optional<tdds::Reader<msg::LocalControl>> locals;
    std::optional<tdds::Reader<msg::Command>> cmds;
    if (observe) {
      states.emplace(part, passive(tdds::qos::plant_state_reader(mode, period, tdds::qos::RealtimeLoop{})));
      mems.emplace(part, passive(tdds::qos::membership_reader(mode, period, tdds::qos::RealtimeLoop{})));
      locals.emplace(part, passive(tdds::qos::local_control_reader(mode, period, tdds::qos::RealtimeLoop{})));
      cmds.emplace(part, passive(tdds::qos::command_reader(mode, period, tdds::qos::RealtimeLoop{})));
    }
    tdds::Reader<msg::RunEvent> events(part, tdds::qos::run_event_reader());

    std::vector<std::string> common = {"--domain", std::to_string(domain), "--mode", tdds::to_string(mode),
                                       "--startup-timeout", "120", "--log-level", "warn"};
    if (period_s > 0) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.9g", period_s);
      common.insert(common.end(), {"--period", buf});
    }
    auto start = [&](const std::string& name, const std::string& exe, std::vector<std::string> args) {
      args.insert(args.begin(), (bin / exe).string());
      args.insert(args.end(), common.begin(), common.end());
      children.push_back(Child{name, spawn(args, (dir / (tag + "-" + name + ".log")).string())});
    };
    // The loop services of the deployment table, in its start order (the plant last).
    for (const auto& i : dep.instances(tsmpc::deploy::Role::loop)) {
      std::vector<std::string> args{"--system", system};
      if (i.name == "recorder") args.insert(args.end(), {"--db", (dir / "runs.db").string()});
      if (i.region > 0) args.insert(args.end(), {"--region", std::to_string(i.region)});
      start(i.name, i.service->executable, std::move(args));
    }
    std::printf("dds_bench: %s: %d steps, %s, domain %d, %zu processes from %s%s\n", tag.c_str(), steps,
                period_s > 0 ? ("realtime " + std::to_string(period_s * 1e3) + " ms").c_str() : "lockstep", domain,
                dep.instances(tsmpc::deploy::Role::loop).size(), bin.c_str(), observe ? ", observed on every loop topic" : ", not observed");
    std::fflush(stdout);

    tdds::Waiter w;
    w.attach(events.condition());
    if (observe)
      for (auto* c : {&states->condition(), &mems->condition(), &locals->condition(), &cmds->condition()}) w.attach(*c);
    auto recv_of = [&](const fdds::SampleInfo& info) {
      int64_t r = ns(info.reception_timestamp);
      if (r <= 0) {
        ++recv_fallback;
        r = now_realtime_ns();
      }
      return r;
    };
    auto slot = [&](uint32_t step) -> StepStamps* {
      return step < st.size() ? &st[step] : nullptr;
    };
    std::vector<ProcCost> cost_at_start;
    double steal_at_start = 0;
    Clock::time_point started_at{};
    auto snapshot = [&] {
      std::vector<ProcCost> v;
      for (const auto& c : children) v.push_back(c.proc.running() ? proc_cost(c.proc.pid()) : ProcCost{});
      return v;
    };
    const auto give_up = Clock::now() + std::chrono::seconds(900);
    std::optional<Clock::time_point> after_stop;
    while (Clock::now() < give_up) {
      w.wait(std::chrono::milliseconds(200));
      fdds::SampleInfo info;
      msg::PlantState s;
      while (observe && states->take(s, info))
        if (auto* p = slot(s.step())) {
          p->state = {ns(info.source_timestamp), recv_of(info)};
          if (!first_state_ns) first_state_ns = p->state.recv;
          ++n_samples;
        }
      msg::Membership m;
      while (observe && mems->take(m, info))
        if (auto* p = slot(m.step())) {
          p->mem = {ns(info.source_timestamp), recv_of(info)};
          ++n_samples;
        }
      msg::LocalControl l;
      while (observe && locals->take(l, info))
        if (auto* p = slot(l.step()); p && l.region() >= 1 && l.region() <= dep.regions()) {
          p->local[static_cast<std::size_t>(l.region() - 1)] = {ns(info.source_timestamp), recv_of(info)};
          ++n_samples;
        }
      msg::Command c;
      while (observe && cmds->take(c, info))
        if (auto* p = slot(c.step())) {
          p->cmd = {ns(info.source_timestamp), recv_of(info)};
          ++n_samples;
        }
      msg::RunEvent e;
      while (events.take(e, info)) {
        if (e.kind() == msg::RunEventKind::EVENT_START && e.source() == "plant" && cost_at_start.empty()) {
          cost_at_start = snapshot();
          steal_at_start = steal_s();
          started_at = Clock::now();
        }
        if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && !stopped) {
          stopped = true;
          if (!cost_at_start.empty()) {
            const double wall = std::chrono::duration<double>(Clock::now() - started_at).count();
            if (wall > 0)
              res.steal_pct = 100.0 * (steal_s() - steal_at_start) / (wall * std::thread::hardware_concurrency());
            const auto end = snapshot();
            for (std::size_t i = 0; i < children.size(); ++i) {
              res.names.push_back(children[i].name);
              res.cost.push_back({end[i].cpu_s - cost_at_start[i].cpu_s, end[i].ctx - cost_at_start[i].ctx});
            }
          }
          stop_ns = recv_of(info);
          const std::string text = e.text().to_string();
          plant_steps_per_s = std::atof(field_after(text, "steps_per_s").c_str());
          plant_wall = std::atof(field_after(text, "wall_s").c_str());
          res.missed = std::atol(field_after(text, "missed_commands").c_str());
          res.late = std::atol(field_after(text, "late_commands").c_str());
          res.degraded = std::atol(field_after(text, "degraded_commands").c_str());
          after_stop = Clock::now();
        }
        if (e.kind() == msg::RunEventKind::EVENT_FAULT)
          std::printf("  fault event from %s at step %u: %s\n", e.source().to_string().c_str(), e.step(),
                      e.text().to_string().c_str());
      }
      // After the stop: a short drain for samples in flight, then out.
      if (after_stop && Clock::now() - *after_stop > std::chrono::milliseconds(500)) break;
      if (reap(children) && !stopped) {
        std::fprintf(stderr, "dds_bench: every process exited before the stop event\n");
        rc = 1;
        break;
      }
    }
    if (!stopped && rc == 0) {
      std::fprintf(stderr, "dds_bench: no stop event within the time limit\n");
      rc = 1;
    }
    reap_until(children, std::chrono::milliseconds(20000));  // --exit-on-stop: they leave on their own
    stop_all(children);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_bench: error: %s\n", e.what());
    stop_all(children);
    rc = 1;
  }
  for (const auto& c : children)
    if (const auto& e = c.proc.exit(); e && !e->success())
      std::printf("  %s: %s %d (log %s)\n", c.name.c_str(), e->signaled ? "signal" : "exit", e->value,
                  (dir / (tag + "-" + c.name + ".log")).c_str());

  return res;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 3000, domain = 232, runs = 3;
  double period_s = 0;
  bool keep = false;
  std::string source = std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--steps" && i + 1 < argc)
      steps = std::atoi(argv[++i]);
    else if (a == "--domain" && i + 1 < argc)
      domain = std::atoi(argv[++i]);
    else if (a == "--runs" && i + 1 < argc)
      runs = std::atoi(argv[++i]);
    else if (a == "--system" && i + 1 < argc)
      source = argv[++i];
    else if (a == "--period" && i + 1 < argc)
      period_s = std::atof(argv[++i]);
    else if (a == "--keep")
      keep = true;
    else {
      std::fprintf(stderr, "usage: dds_bench [--steps N] [--runs N] [--domain 0..232] [--system FILE] [--period S] [--keep]\n");
      return 2;
    }
  }
  if (steps < 10 || domain < 0 || domain > 232 || runs < 1 || runs > 50 || !(period_s >= 0 && period_s <= 1)) {
    std::fprintf(stderr, "dds_bench: --steps >= 10, --runs 1..50, --domain 0..232, --period 0..1 s (0 = lockstep)\n");
    return 2;
  }
  const fs::path bin = proc::self_dir();
  char tmpl[] = "/tmp/dds-bench-XXXXXX";
  if (!::mkdtemp(tmpl)) {
    std::perror("mkdtemp");
    return 1;
  }
  const fs::path dir = tmpl;
  const std::string load_before = loadavg();

  // The system configuration (default paper-step) with scenario.steps overridden.
  std::string yaml;
  {
    std::ifstream in(source);
    if (!in) {
      std::fprintf(stderr, "dds_bench: cannot read --system %s\n", source.c_str());
      std::error_code ec;
      fs::remove_all(dir, ec);
      return 2;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    yaml = ss.str();
  }
  const std::regex steps_re(R"(\n  steps: *[0-9]+)");
  if (!std::regex_search(yaml, steps_re)) {
    std::fprintf(stderr, "dds_bench: no scenario.steps in %s\n", source.c_str());
    std::error_code ec;
    fs::remove_all(dir, ec);
    return 1;
  }
  yaml = std::regex_replace(yaml, steps_re, "\n  steps: " + std::to_string(steps), std::regex_constants::format_first_only);
  yaml = tsmpc::control::with_model_named_absolutely(yaml, fs::path(source).parent_path());
  const std::string system = (dir / "system.yaml").string();
  std::ofstream(system) << yaml;

  // Throughput without the observer (runs times: the machine is shared), then one observed run
  // for the latencies; the in-process loop after them, in the same invocation.
  int rc = 0;
  std::vector<double> unobserved;
  std::vector<RunResult> costed;  // unobserved runs with a cost snapshot
  std::vector<std::string> misses;  // realtime: the plant's report of each run
  auto miss_line = [&](const RunResult& r, const std::string& tag) {
    if (period_s > 0 && r.missed >= 0)
      misses.push_back(tag + ": missed " + std::to_string(r.missed) + " of " + std::to_string(steps) + " periods (" +
                       std::to_string(100.0 * double(r.missed) / steps).substr(0, 5) + " %), late " +
                       std::to_string(r.late) + ", degraded " + std::to_string(r.degraded) + "; steal " +
                       std::to_string(r.steal_pct).substr(0, 4) + " % of the CPUs");
  };
  for (int i = 0; i < runs; ++i) {
    RunResult r = run_system(bin, dir, system, steps, domain, period_s, false, "unobserved-" + std::to_string(i + 1));
    miss_line(r, "unobserved " + std::to_string(i + 1));
    if (r.rc) rc = r.rc;
    else unobserved.push_back(r.plant_steps_per_s);
    if (!r.rc && !r.cost.empty()) {
      r.st.clear();
      costed.push_back(std::move(r));
    }
  }
  RunResult obs = run_system(bin, dir, system, steps, domain, period_s, true, "observed");
  miss_line(obs, "observed");
  if (obs.rc) rc = obs.rc;
  const std::string load_after = loadavg();
  const auto& st = obs.st;
  const double plant_steps_per_s = obs.plant_steps_per_s, plant_wall = obs.plant_wall;
  const int64_t first_state_ns = obs.first_state_ns, stop_ns = obs.stop_ns;
  const uint64_t n_samples = obs.n_samples, recv_fallback = obs.recv_fallback;
  double bench_steps_per_s = NAN;

  // In-process loop of the same scenario, same run.
  double inproc_steps_per_s = NAN, inproc_wall = NAN;
  try {
    const auto cfg = tsmpc::control::load_system_config(system);
    const auto t0 = Clock::now();
    const auto res = tsmpc::control::run_closed_loop(cfg, cfg.tuning);
    inproc_wall = std::chrono::duration<double>(Clock::now() - t0).count();
    inproc_steps_per_s = double(res.steps.size()) / inproc_wall;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_bench: in-process loop: %s\n", e.what());
    rc = 1;
  }

  // Hops (us).
  std::vector<double> d_state, d_mem, d_local, d_cmd;  // delivery to the bench: recv - src
  std::vector<double> h_mem, h_local, h_local_each, h_cmd, h_next, s2a, cycle;
  // Realtime: the same hops over the steps whose command reached the bench a period or more after
  // their state was written (late at the plant, give or take the two deliveries' difference).
  std::vector<double> l_mem, l_local, l_cmd, l_s2a;
  const double us = 1e-3;
  std::size_t complete = 0;
  for (std::size_t k = 0; k < st.size(); ++k) {
    const auto& p = st[k];
    if (p.state.seen()) d_state.push_back(double(p.state.recv - p.state.src) * us);
    if (p.mem.seen()) d_mem.push_back(double(p.mem.recv - p.mem.src) * us);
    if (p.cmd.seen()) d_cmd.push_back(double(p.cmd.recv - p.cmd.src) * us);
    int64_t last_local = 0;
    bool all_local = true;
    for (const auto& l : p.local) {
      if (!l.seen()) { all_local = false; continue; }
      d_local.push_back(double(l.recv - l.src) * us);
      if (p.state.seen()) h_local_each.push_back(double(l.src - p.state.src) * us);
      last_local = std::max(last_local, l.src);
    }
    if (!p.state.seen()) continue;
    if (p.mem.seen()) h_mem.push_back(double(p.mem.src - p.state.src) * us);
    if (all_local) h_local.push_back(double(last_local - p.state.src) * us);
    if (p.cmd.seen()) {
      s2a.push_back(double(p.cmd.recv - p.state.src) * us);
      const bool late_step = period_s > 0 && double(p.cmd.recv - p.state.src) * 1e-9 >= period_s;
      if (late_step) l_s2a.push_back(s2a.back());
      if (late_step && p.mem.seen()) l_mem.push_back(double(p.mem.src - p.state.src) * us);
      if (late_step && all_local) l_local.push_back(double(last_local - p.state.src) * us);
      if (all_local && p.mem.seen()) {
        h_cmd.push_back(double(p.cmd.src - std::max(last_local, p.mem.src)) * us);
        if (late_step) l_cmd.push_back(h_cmd.back());
        ++complete;
      }
      if (k + 1 < st.size() && st[k + 1].state.seen()) h_next.push_back(double(st[k + 1].state.src - p.cmd.src) * us);
    }
    if (k + 1 < st.size() && st[k + 1].state.seen()) cycle.push_back(double(st[k + 1].state.src - p.state.src) * us);
  }
  if (first_state_ns && stop_ns > first_state_ns)
    bench_steps_per_s = double(steps) / (double(stop_ns - first_state_ns) * 1e-9);

  std::printf("\nload average before: %s, after: %s (%u CPUs)\n", load_before.c_str(), load_after.c_str(),
              std::thread::hardware_concurrency());
  std::printf("samples seen by the bench: %llu (steps with every sample: %zu of %d)%s\n",
              static_cast<unsigned long long>(n_samples), complete, steps,
              recv_fallback ? " [reception_timestamp missing: bench clock at take() used]" : "");
  const Stats u = stats(unobserved);
  double u_min = NAN;
  if (!unobserved.empty()) u_min = *std::min_element(unobserved.begin(), unobserved.end());
  std::printf("\n| throughput | steps/s | wall s |\n|---|---|---|\n");
  std::printf("| loop processes, not observed: median of %zu runs (min, max), plant's report | %.0f (%.0f, %.0f) | |\n",
              u.n, u.median, u_min, u.max);
  std::printf("| loop processes, observed: plant's report | %.0f | %.3f |\n", plant_steps_per_s, plant_wall);
  std::printf("| loop processes, observed: bench (first state -> stop event) | %.0f | %.3f |\n", bench_steps_per_s,
              first_state_ns && stop_ns ? double(stop_ns - first_state_ns) * 1e-9 : NAN);
  std::printf("| in-process run_closed_loop | %.0f | %.3f |\n", inproc_steps_per_s, inproc_wall);
  std::printf("| ratio distributed (not observed, median) / in-process | %.3f | |\n", u.median / inproc_steps_per_s);
  std::printf("| ratio distributed (observed) / in-process | %.3f | |\n", plant_steps_per_s / inproc_steps_per_s);

  for (const auto& m : misses) std::printf("realtime, %s\n", m.c_str());
  std::printf("\n| latency (us) | n | median | p90 | p99 | max |\n|---|---|---|---|---|---|\n");
  auto row = [](const char* name, const std::vector<double>& v) {
    const Stats s = stats(v);
    std::printf("| %s | %zu | %.1f | %.1f | %.1f | %.1f |\n", name, s.n, s.median, s.p90, s.p99, s.max);
  };
  row("hop state(k) -> membership(k) written", h_mem);
  row("hop state(k) -> local_control(k) written (each region)", h_local_each);
  row("hop state(k) -> slowest local_control(k) written", h_local);
  row("hop last input of k -> command(k) written", h_cmd);
  row("hop command(k) written -> state(k+1) written", h_next);
  row("sensor-to-actuator: state(k) written -> command(k) received", s2a);
  row("cycle: state(k) -> state(k+1) written", cycle);
  row("delivery plant_state (bench recv - src)", d_state);
  row("delivery membership", d_mem);
  row("delivery local_control", d_local);
  row("delivery command", d_cmd);
  if (period_s > 0) {
    row("late steps: sensor-to-actuator", l_s2a);
    row("late steps: state(k) -> membership(k) written", l_mem);
    row("late steps: state(k) -> slowest local_control(k) written", l_local);
    row("late steps: last input of k -> command(k) written", l_cmd);
  }

  // Cost per step, not observed: per process, the median over the runs (start -> stop events).
  if (!costed.empty()) {
    std::printf("\n| cost per step, not observed (median of %zu runs) | CPU us | context switches |\n|---|---|---|\n",
                costed.size());
    std::vector<double> cpu_total, ctx_total;
    for (const auto& r : costed) {
      double c = 0, x = 0;
      for (const auto& p : r.cost) { c += p.cpu_s; x += p.ctx; }
      cpu_total.push_back(c * 1e6 / steps);
      ctx_total.push_back(x / steps);
    }
    const auto& names = costed.front().names;
    for (std::size_t i = 0; i < names.size(); ++i) {
      std::vector<double> c, x;
      for (const auto& r : costed)
        if (i < r.cost.size()) {
          c.push_back(r.cost[i].cpu_s * 1e6 / steps);
          x.push_back(r.cost[i].ctx / steps);
        }
      std::printf("| %s | %.0f | %.1f |\n", names[i].c_str(), stats(c).median, stats(x).median);
    }
    std::printf("| **all %zu processes** | **%.0f** | **%.1f** |\n", names.size(), stats(cpu_total).median,
                stats(ctx_total).median);
  }

  // Clean up: segments no live process holds.
  {
    proc::Options o;
    o.argv = {"fastdds", "shm", "clean"};
    o.search_path = true;
    o.out = proc::Stream::file(dir / "shm-clean.log");
    o.err = proc::Stream::to_stdout();
    try {
      proc::run(o, std::chrono::seconds(30), std::chrono::seconds(5));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dds_bench: fastdds shm clean: %s\n", e.what());
    }
  }
  if (!keep && rc == 0) {
    std::error_code ec;
    fs::remove_all(dir, ec);
  } else {
    std::printf("work dir kept: %s\n", dir.c_str());
  }
  return rc;
}
