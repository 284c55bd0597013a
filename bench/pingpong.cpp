// pingpong: the middleware floor of this machine, for dds_bench's cost per delivery to be read
// against. Two processes ping-pong a PlantState (the loop's largest sample) over Fast DDS with the
// loop's own lockstep QoS (qos::plant_state_writer/reader: reliable, KEEP_ALL, the closed default
// transports, i.e. shared memory) and the services' receive-thread dispatch (Reader::on_data:
// each side answers from the middleware's receive thread, as the services' hot paths do).
//
// Per run: round trips/s, round-trip latency (median, p99), CPU time and context switches of each
// process per round trip (/proc, every thread), and CPU per delivery = both processes' CPU per
// round trip / 2 (a round trip is two deliveries). --runs runs, medians printed.
//
// Usage: pingpong [--round-trips N (20000)] [--warmup N (1000)] [--runs N (3)] [--domain D (76)]
// Never a test: it prints a table. The pong child is terminated and reaped (proc::Child).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/topics.hpp>

#include "proc/process.hpp"

namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

constexpr const char* kPing = "tsmpc_bench/ping";
constexpr const char* kPong = "tsmpc_bench/pong";

struct Cost {
  double cpu_s = 0;      // utime + stime, every thread
  long switches = 0;     // voluntary + involuntary, every thread
};

Cost cost_of(pid_t pid) {
  Cost c;
  const std::string base = "/proc/" + std::to_string(pid);
  {
    std::ifstream f(base + "/stat");
    std::string line;
    std::getline(f, line);
    std::istringstream in(line.substr(line.rfind(')') + 2));
    std::string field;
    for (int i = 3; i <= 15 && in >> field; ++i) {
      if (i == 14 || i == 15) c.cpu_s += std::stod(field) / static_cast<double>(::sysconf(_SC_CLK_TCK));
    }
  }
  for (const auto& task : std::filesystem::directory_iterator(base + "/task")) {
    std::ifstream f(task.path() / "status");
    std::string key;
    long value = 0;
    while (f >> key) {
      if (key == "voluntary_ctxt_switches:" || key == "nonvoluntary_ctxt_switches:") {
        f >> value;
        c.switches += value;
      }
    }
  }
  return c;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

double median(std::vector<double> v) { return percentile(std::move(v), 0.5); }

void wait_matched(tdds::Writer<msg::PlantState>& w, tdds::Reader<msg::PlantState>& r) {
  tdds::Waiter ws;
  ws.attach(w.condition(fdds::StatusMask::publication_matched()));
  ws.attach(r.condition(fdds::StatusMask::subscription_matched()));
  const auto until = Clock::now() + std::chrono::seconds(30);
  while (w.matched() < 1 || r.matched() < 1) {
    if (Clock::now() > until) throw std::runtime_error("pingpong: the other process never matched");
    ws.wait(until - Clock::now());
  }
}

// The echo side: every ping is written back from the receive thread.
int pong(int domain) {
  auto part = tdds::Participant::create(domain, "tsmpc-bench-pong");
  tdds::Writer<msg::PlantState> out(part, tdds::qos::plant_state_writer(tdds::Mode::lockstep, {}, tdds::qos::RealtimeLoop{}), kPong);
  tdds::Reader<msg::PlantState> in(part, tdds::qos::plant_state_reader(tdds::Mode::lockstep, {}, tdds::qos::RealtimeLoop{}), kPing);
  std::mutex lock;
  std::mutex done_m;
  std::condition_variable done_cv;
  bool done = false;
  auto hot = in.on_data(lock, [&] {
    msg::PlantState s;
    while (in.take(s)) {
      if (s.step() == UINT32_MAX) {  // the ping side's end
        std::lock_guard g(done_m);
        done = true;
        done_cv.notify_one();
        return;
      }
      out.write(s);
    }
  });
  wait_matched(out, in);
  std::unique_lock g(done_m);
  done_cv.wait(g, [&] { return done; });
  hot.stop();
  return 0;
}

struct Run {
  double rt_per_s = 0, rtt_median_us = 0, rtt_p99_us = 0;
  double ping_cpu_us = 0, pong_cpu_us = 0, ping_cs = 0, pong_cs = 0;  // per round trip
};

Run ping(int domain, int round_trips, int warmup) {
  tsmpc::proc::Options po;
  po.argv = {tsmpc::proc::self_path().string(), "--pong", "--domain", std::to_string(domain)};
  po.parent_death_signal = SIGTERM;
  tsmpc::proc::Child child = tsmpc::proc::Child::spawn(po);

  auto part = tdds::Participant::create(domain, "tsmpc-bench-ping");
  tdds::Writer<msg::PlantState> out(part, tdds::qos::plant_state_writer(tdds::Mode::lockstep, {}, tdds::qos::RealtimeLoop{}), kPing);
  tdds::Reader<msg::PlantState> in(part, tdds::qos::plant_state_reader(tdds::Mode::lockstep, {}, tdds::qos::RealtimeLoop{}), kPong);
  wait_matched(out, in);

  const int total = warmup + round_trips;
  std::vector<Clock::time_point> sent(static_cast<std::size_t>(total));
  std::vector<double> rtt_us;
  rtt_us.reserve(static_cast<std::size_t>(round_trips));
  std::mutex lock;
  std::mutex done_m;
  std::condition_variable done_cv;
  bool done = false;
  Cost ping0, pong0;
  Clock::time_point t0;
  msg::PlantState s;
  auto hot = in.on_data(lock, [&] {
    msg::PlantState back;
    while (in.take(back)) {
      const auto k = static_cast<int>(back.step());
      const auto now = Clock::now();
      if (k >= warmup) rtt_us.push_back(std::chrono::duration<double, std::micro>(now - sent[static_cast<std::size_t>(k)]).count());
      if (k + 1 == warmup) {  // the timed phase starts with the next ping
        ping0 = cost_of(::getpid());
        pong0 = cost_of(child.pid());
        t0 = Clock::now();
      }
      if (k + 1 == total) {
        std::lock_guard g(done_m);
        done = true;
        done_cv.notify_one();
        return;
      }
      s.step(static_cast<uint32_t>(k + 1));
      sent[static_cast<std::size_t>(k + 1)] = Clock::now();
      out.write(s);
    }
  });
  s.step(0);
  sent[0] = Clock::now();
  out.write(s);
  {
    std::unique_lock g(done_m);
    if (!done_cv.wait_for(g, std::chrono::seconds(120), [&] { return done; }))
      throw std::runtime_error("pingpong: no answer within 120 s");
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  const Cost ping1 = cost_of(::getpid()), pong1 = cost_of(child.pid());
  hot.stop();
  s.step(UINT32_MAX);
  out.write(s);
  out.wait_acked(std::chrono::milliseconds(1000));
  child.wait(std::chrono::milliseconds(5000));

  Run r;
  const double n = round_trips;
  r.rt_per_s = n / wall;
  r.rtt_median_us = median(rtt_us);
  r.rtt_p99_us = percentile(rtt_us, 0.99);
  r.ping_cpu_us = 1e6 * (ping1.cpu_s - ping0.cpu_s) / n;
  r.pong_cpu_us = 1e6 * (pong1.cpu_s - pong0.cpu_s) / n;
  r.ping_cs = static_cast<double>(ping1.switches - ping0.switches) / n;
  r.pong_cs = static_cast<double>(pong1.switches - pong0.switches) / n;
  return r;
}

int arg_int(int& i, int argc, char** argv) {
  if (i + 1 >= argc) throw std::runtime_error(std::string("pingpong: ") + argv[i] + " needs a value");
  return std::stoi(argv[++i]);
}

}  // namespace

int main(int argc, char** argv) {
  int round_trips = 20000, warmup = 1000, runs = 3, domain = 76;
  bool is_pong = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--round-trips") round_trips = arg_int(i, argc, argv);
      else if (a == "--warmup") warmup = arg_int(i, argc, argv);
      else if (a == "--runs") runs = arg_int(i, argc, argv);
      else if (a == "--domain") domain = arg_int(i, argc, argv);
      else if (a == "--pong") is_pong = true;
      else throw std::runtime_error("pingpong: unknown argument '" + a + "'");
    }
    if (round_trips < 1 || warmup < 1 || runs < 1 || domain < 0 || domain > 232)
      throw std::runtime_error("pingpong: --round-trips, --warmup and --runs must be >= 1, --domain in 0..232");
    if (is_pong) return pong(domain);

    std::vector<Run> all;
    for (int k = 0; k < runs; ++k) all.push_back(ping(domain, round_trips, warmup));
    auto med = [&](double Run::*f) {
      std::vector<double> v;
      for (const auto& r : all) v.push_back(r.*f);
      return median(v);
    };
    const double cpu_rt = med(&Run::ping_cpu_us) + med(&Run::pong_cpu_us);
    std::printf("| pingpong, PlantState, loop QoS (lockstep), receive-thread dispatch; median of %d runs of %d round trips | |\n",
                runs, round_trips);
    std::printf("|---|---:|\n");
    std::printf("| round trips/s | %.0f |\n", med(&Run::rt_per_s));
    std::printf("| round trip median / p99, us | %.0f / %.0f |\n", med(&Run::rtt_median_us), med(&Run::rtt_p99_us));
    std::printf("| CPU us per round trip: ping / pong | %.1f / %.1f |\n", med(&Run::ping_cpu_us), med(&Run::pong_cpu_us));
    std::printf("| context switches per round trip: ping / pong | %.2f / %.2f |\n", med(&Run::ping_cs), med(&Run::pong_cs));
    std::printf("| **CPU us per delivery** (both processes, half a round trip) | **%.1f** |\n", cpu_rt / 2);
    std::printf("| context switches per delivery | %.2f |\n", (med(&Run::ping_cs) + med(&Run::pong_cs)) / 2);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
