// sec_probe: a small DDS participant for the security tests (its security comes from the
// environment like every service's: TSMPC_SECURITY_DIR, TSMPC_SECURITY_IDENTITY).
//   sec_probe pub-state   DOMAIN SECONDS            PlantState writer (10 ms)
//   sec_probe sub-state   DOMAIN SECONDS            PlantState reader
//   sec_probe pub-command DOMAIN SECONDS RUN_ID     wild Commands for steps 0..999 (1 ms)
//   sec_probe pub-local   DOMAIN SECONDS REGION     LocalControl samples claiming REGION (10 ms)
//   sec_probe sub-local   DOMAIN SECONDS            LocalControl reader
//   sec_probe latency     DOMAIN SECONDS [PERIOD_S] observer (used by scripts/soak.sh): for each
//                         step, the time from PlantState k to Command k at this process (one
//                         full loop state -> workers/estimator -> blender -> command); prints
//                         "latency n=.. p50_us=.. p90_us=.. p99_us=.. p999_us=.. max_us=..".
// Prints "writer-refused: ..." when the writer cannot be created, "matched N" on every change of
// the matched count, and at the end "summary matched_max=M received=R refused=F".
#include <algorithm>
#include <csignal>
#include <chrono>
#include <map>
#include <vector>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <thread>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/service.hpp>

namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;
using Clock = std::chrono::steady_clock;

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_term(int) { g_stop = 1; }
struct Counter {
  int last = -1, max = 0;
  void see(int m) {
    if (m != last) {
      std::printf("matched %d\n", m);
      std::fflush(stdout);
      last = m;
    }
    if (m > max) max = m;
  }
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"sec_probe MODE DOMAIN SECONDS [ARG]: a participant of the tests' own"};
  std::string mode, arg;
  int domain = 0;
  double seconds = 0;
  app.add_option("mode", mode, "pub-state | pub-command | pub-local | sub-state | sub-local | latency")->required();
  app.add_option("domain", domain, "DDS domain")->required()->check(CLI::Range(0, 232));
  app.add_option("seconds", seconds, "how long")->required();
  app.add_option("arg", arg, "mode's argument");
  // Security and deployment from the environment the tests set (TSMPC_SECURITY_DIR, ...).
  tdds::qos::TrustSettings trust;
  tdds::add_participant_options(app, trust);
  tdds::parse_or_exit(app, argc, argv);
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  const auto rt = tdds::Mode::realtime;
  const tdds::Period period = std::chrono::milliseconds(10);
  try {
    // It announces the service of its identity (admission.hpp), on ports of its own.
    tdds::qos::ParticipantSettings settings;
    settings.participant_id = tdds::qos::extra_participant_id();
    settings.regions = 4;  // the material of init.sh without --regions
    settings.trust = trust;
    const std::string id = trust.security_identity.empty() ? "probe" : trust.security_identity;
    auto p = tdds::Participant::create(domain, "tsmpc-" + id, settings);
    std::printf("participant created\n");
    std::fflush(stdout);
    Counter c;
    uint64_t received = 0;
    if (mode == "pub-state" || mode == "pub-command" || mode == "pub-local") {
      try {
        if (mode == "pub-state") {
          tdds::Writer<msg::PlantState> w(p, tdds::qos::plant_state_writer(rt, period, tdds::qos::RealtimeLoop{}));
          msg::PlantState s;
          for (uint32_t k = 0; Clock::now() < end; ++k) {
            s.step(k);
            w.write(s);
            c.see(w.matched());
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
          }
        } else if (mode == "pub-command") {
          tdds::Writer<msg::Command> w(p, tdds::qos::command_writer(rt, period, tdds::qos::RealtimeLoop{}));
          msg::Command m;
          m.run_id(arg);
          m.u({1e3, -1e3, 1e3});
          m.regions_mask(0x0F);
          for (uint32_t k = 0; Clock::now() < end; k = (k + 1) % 1000) {
            m.step(k);
            w.write(m);
            c.see(w.matched());
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
          }
        } else {
          tdds::Writer<msg::LocalControl> w(p, tdds::qos::local_control_writer(rt, period, tdds::qos::RealtimeLoop{}, 1000));
          msg::LocalControl m;
          m.region(static_cast<uint8_t>(std::atoi(arg.c_str())));
          m.u({1e3, 1e3, 1e3});
          for (uint32_t k = 0; Clock::now() < end; ++k) {
            m.step(k);
            w.write(m);
            c.see(w.matched());
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
          }
        }
      } catch (const tdds::DdsError& e) {
        std::printf("writer-refused: %s\n", e.what());
        std::fflush(stdout);
        return 0;
      }
    } else if (mode == "sub-state") {
      tdds::Reader<msg::PlantState> r(p, tdds::qos::plant_state_reader(rt, period, tdds::qos::RealtimeLoop{}));
      msg::PlantState s;
      while (Clock::now() < end) {
        while (r.take(s)) ++received;
        c.see(r.matched());
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    } else if (mode == "sub-local") {
      tdds::Reader<msg::LocalControl> r(p, tdds::qos::local_control_reader(rt, period, tdds::qos::RealtimeLoop{}));
      msg::LocalControl s;
      while (Clock::now() < end) {
        while (r.take(s)) ++received;
        c.see(r.matched());
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    } else if (mode == "latency") {
      const tdds::Period per = std::chrono::duration_cast<tdds::Period>(
          std::chrono::duration<double>(arg.empty() ? 0.001 : std::atof(arg.c_str())));
      tdds::Reader<msg::PlantState> states(p, tdds::qos::plant_state_reader(rt, per, tdds::qos::RealtimeLoop{}));
      tdds::Reader<msg::Command> cmds(p, tdds::qos::command_reader(rt, per, tdds::qos::RealtimeLoop{}));
      tdds::Waiter w;
      w.attach(states.condition());
      w.attach(cmds.condition());
      std::map<uint32_t, Clock::time_point> seen;
      std::vector<double> us;
      msg::PlantState s;
      msg::Command m;
      std::signal(SIGTERM, on_term);
      std::signal(SIGINT, on_term);
      while (Clock::now() < end && !g_stop) {
        w.wait(std::chrono::milliseconds(100));
        const auto now = Clock::now();
        while (states.take(s)) seen.emplace(s.step(), now);
        while (cmds.take(m)) {
          auto it = seen.find(m.step());
          if (it != seen.end()) {
            us.push_back(std::chrono::duration<double, std::micro>(now - it->second).count());
            seen.erase(seen.begin(), std::next(it));
          }
        }
        if (seen.size() > 100000) seen.clear();
      }
      std::sort(us.begin(), us.end());
      auto q = [&](double f) { return us.empty() ? 0.0 : us[std::min(us.size() - 1, static_cast<std::size_t>(f * static_cast<double>(us.size())))]; };
      std::printf("latency n=%zu p50_us=%.0f p90_us=%.0f p99_us=%.0f p999_us=%.0f max_us=%.0f\n", us.size(), q(0.5),
                  q(0.9), q(0.99), q(0.999), us.empty() ? 0.0 : us.back());
      return 0;
    } else {
      std::fprintf(stderr, "sec_probe: unknown mode %s\n", mode.c_str());
      return 2;
    }
    std::printf("summary matched_max=%d received=%llu refused=%llu\n", c.max, static_cast<unsigned long long>(received),
                static_cast<unsigned long long>(p->partition_refusals()));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sec_probe: error: %s\n", e.what());
    return 1;
  }
}
