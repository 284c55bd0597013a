// tsmpcctl: operates a running tsmpc deployment over DDS (docs/operations.md).
//   tsmpcctl status [--domain D]
//   tsmpcctl swap --region N --tuning FILE [--domain D] [--system FILE] [--strength S]
// Everything goes over the admin topics (tsmpc/admin_request, tsmpc/admin_reply) of the same
// DDS domain as the loop: no side channel to the launcher. `swap` starts the new worker itself
// (a detached process, --takeover, a higher strength); the worker and the region's owner agree on
// the step boundary, the old owner exits; tsmpcctl reports the step from the blender's
// controller_change event.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/service.hpp>
#include <tsmpc/dds/topics.hpp>

#include "control/config.hpp"
#include "deploy/deployment.hpp"
#include "proc/exit_code.hpp"
#include "proc/process.hpp"

namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;
namespace fdds = eprosima::fastdds::dds;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
using tsmpc::ExitCode;

namespace {


// Its security identity is tsmpcctl's (deploy/deployment.hpp) unless one is given.
tdds::qos::TrustSettings with_identity(tdds::qos::TrustSettings t) {
  if (t.security_identity.empty()) t.security_identity = "tsmpcctl";
  return t;
}

// The admin endpoints of one tsmpcctl invocation.
struct Bus {
  Bus(int domain, tdds::qos::TrustSettings trust)
      : part(tdds::Participant::create(domain, "tsmpcctl-" + std::to_string(::getpid()), {.trust = with_identity(trust)})),
        requests(part, tdds::qos::run_event_writer()),
        replies(part, tdds::qos::run_event_reader()),
        events(part, tdds::qos::run_event_reader()),
        infos(part, tdds::qos::run_info_reader()) {
    w.attach(replies.condition());
    w.attach(events.condition());
    w.attach(infos.condition());
    w.attach(requests.condition(fdds::StatusMask::publication_matched()));
  }
  tdds::ParticipantPtr part;
  tdds::Writer<msg::AdminRequest> requests;
  tdds::Reader<msg::AdminReply> replies;
  tdds::Reader<msg::RunEvent> events;
  tdds::Reader<msg::RunInfo> infos;
  tdds::Waiter w;
  std::optional<msg::RunInfo> info;
  fdds::InstanceHandle_t info_writer;  // the plant's RunInfo writer
  std::vector<msg::AdminReply> got;  // replies to our request
  std::vector<msg::RunEvent> changes;  // controller_change events (blender)
  std::vector<msg::AdminReply> others;  // unsolicited replies (grants, retirements)
  std::string request_id;
  int requests_sent = 0;

  void drain() {
    msg::RunInfo ri;
    while (infos.take(ri)) {
      // A live run's RunInfo over a replay's (tsmpc-replay, mode replay): swap joins the live one.
      if (ri.mode() == "replay" && info && info->mode() != "replay") continue;
      info = ri;
      info_writer = infos.last_writer();
    }
    msg::AdminReply r;
    while (replies.take(r)) {
      if (!request_id.empty() && r.request_id() == request_id)
        got.push_back(r);
      else
        others.push_back(r);
    }
    msg::RunEvent e;
    while (events.take(e))
      if (e.kind() == msg::RunEventKind::EVENT_CONTROLLER_CHANGE && e.source() == "blender") changes.push_back(e);
  }

  // Discovery: waits until the admin readers matched our writer and the count is stable.
  int discover(std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    int last = -1;
    auto stable_since = Clock::now();
    while (Clock::now() < until) {
      const int m = requests.matched();
      if (m != last) {
        last = m;
        stable_since = Clock::now();
      }
      if (m > 0 && Clock::now() - stable_since > 300ms) break;
      w.wait(50ms);
      drain();
    }
    return last;
  }

  // STATUS to everyone; collects replies until none came for 300 ms (at most `timeout`).
  std::vector<msg::AdminReply> status(std::chrono::milliseconds timeout) {
    request_id = "tsmpcctl-" + std::to_string(::getpid()) + "-status-" + std::to_string(++requests_sent);
    got.clear();
    msg::AdminRequest rq;
    rq.request_id(request_id);
    rq.kind(msg::AdminKind::ADMIN_STATUS);
    rq.region(0);
    rq.sender("tsmpcctl-" + std::to_string(::getpid()));
    requests.write(rq);
    const auto until = Clock::now() + timeout;
    std::size_t n = 0;
    auto quiet_since = Clock::now();
    while (Clock::now() < until) {
      w.wait(50ms);
      drain();
      if (got.size() != n) {
        n = got.size();
        quiet_since = Clock::now();
      }
      if (n > 0 && Clock::now() - quiet_since > 300ms) break;
    }
    return got;
  }
};

std::string lambda_summary(const std::vector<double>& l) {
  if (l.empty()) return "-";
  const auto [mn, mx] = std::minmax_element(l.begin(), l.end());
  char buf[96];
  if (*mn == *mx)
    std::snprintf(buf, sizeof buf, "%zu x %.4g", l.size(), *mn);
  else
    std::snprintf(buf, sizeof buf, "%zu in [%.4g, %.4g]", l.size(), *mn, *mx);
  return buf;
}

struct Region {
  std::optional<msg::AdminReply> owner;       // the blender's view
  std::vector<msg::AdminReply> workers;
};

std::map<int, Region> by_region(const std::vector<msg::AdminReply>& rs) {
  std::map<int, Region> m;
  for (const auto& r : rs) {
    if (r.kind() == msg::AdminKind::ADMIN_OWNER)
      m[r.region()].owner = r;
    else if (r.kind() == msg::AdminKind::ADMIN_STATUS)
      m[r.region()].workers.push_back(r);
  }
  for (auto& [k, reg] : m)
    std::sort(reg.workers.begin(), reg.workers.end(),
              [](const msg::AdminReply& a, const msg::AdminReply& b) { return a.strength() > b.strength(); });
  return m;
}

int cmd_status(int domain, const tdds::qos::TrustSettings& trust) {
  Bus bus(domain, trust);
  const int matched = bus.discover(3000ms);
  if (matched <= 0) {
    // A replay (tsmpc-replay) publishes a run but has no controller to answer.
    if (bus.info && bus.info->mode() == "replay") {
      std::printf("run %s  mode replay  scenario %s  steps %u  (tsmpc-replay: no controller answers)\n",
                  bus.info->run_id().c_str(), bus.info->scenario().c_str(), bus.info->steps());
      return to_int(ExitCode::ok);
    }
    std::fprintf(stderr, "tsmpcctl: nothing answers on domain %d (no worker or blender running?)\n", domain);
    return to_int(ExitCode::failure);
  }
  const auto rs = bus.status(3000ms);
  if (bus.info)
    std::printf("run %s  mode %s  scenario %s  steps %u  regions %u\n", bus.info->run_id().c_str(),
                bus.info->mode().c_str(), bus.info->scenario().c_str(), bus.info->steps(), bus.info->vertices());
  std::printf("%-6s %-28s %-8s %8s %-13s %4s %4s %-24s %10s\n", "REGION", "CONTROLLER", "ROLE", "STRENGTH", "METHOD",
              "NC", "NP", "LAMBDA", "LAST STEP");
  auto regions = by_region(rs);
  // Every region of the running model, also one whose controllers are silent.
  if (bus.info)
    for (int r = 1; r <= static_cast<int>(bus.info->vertices()); ++r) regions.try_emplace(r);
  for (const auto& [region, reg] : regions) {
    if (!reg.owner && reg.workers.empty()) std::printf("%-6d (no controller answers)\n", region);
    const std::string active = reg.owner ? reg.owner->controller_id().to_string() : std::string();
    for (const auto& w : reg.workers) {
      std::string role = w.role().to_string();
      if (!active.empty()) role = w.controller_id() == active ? "active" : (role == "active" ? "standby" : role);
      std::printf("%-6d %-28s %-8s %8d %-13s %4u %4u %-24s %10s\n", region, w.controller_id().c_str(), role.c_str(),
                  w.strength(), tdds::to_string(w.method()), w.nc(), w.np(), lambda_summary(w.lambda()).c_str(),
                  w.answered() ? std::to_string(w.last_step()).c_str() : "-");
    }
    if (reg.owner && !active.empty())
      std::printf("%-6d blender uses %s since step %u (last blended step %u)\n", region, active.c_str(),
                  reg.owner->step(), reg.owner->last_step());
  }
  return to_int(ExitCode::ok);
}

struct SwapOptions {
  int domain = 0, region = 0, strength = -1;
  std::string tuning, system = "deploy/config/paper-step.yaml", controller_id, log, worker;
  double timeout_s = 30.0;
  bool allow_foreign = false;      // --allow-foreign-tuning, also for the worker
  tdds::qos::TrustSettings trust;  // tsmpcctl's own participant; the worker gets the security options
};

// Region N's controllers, as they answer STATUS. A loaded machine may deliver a worker's reply
// after the quiet window (or before discovery of every admin reader settled): ask again until
// region N answers, up to 10 s.
std::optional<Region> region_status(Bus& bus, int region) {
  std::map<int, Region> regions;
  for (const auto until = Clock::now() + 10s; Clock::now() < until;) {
    regions = by_region(bus.status(3000ms));
    const auto r = regions.find(region);
    if (r != regions.end() && !r->second.workers.empty()) break;
  }
  const auto it = regions.find(region);
  if (it == regions.end() || it->second.workers.empty()) return std::nullopt;
  return it->second;
}

// The deployment the plant announces (admission.hpp): the running system's readers obey only
// workers that announce it. nullopt when the RunInfo writer is not a tsmpc plant.
std::optional<std::string> plant_deployment(Bus& bus) {
  const auto plant = eprosima::fastrtps::rtps::iHandle2GUID(bus.info_writer).guidPrefix;
  std::optional<std::string> deployment;
  for (auto until = Clock::now() + 3s; !deployment && Clock::now() < until; bus.w.wait(100ms))
    for (const auto& [prefix, a] : bus.part->announced_peers())
      if (prefix == plant && a.service == "plant") deployment = a.deployment;
  return deployment;
}

// Starts the new worker detached (own session, output appended to `log`): it outlives tsmpcctl
// on every path. Throws proc::SpawnError.
tsmpc::proc::Child start_worker(const SwapOptions& o, const std::string& id, const std::string& mode, double period_s,
                                int strength, const std::string& log) {
  std::string worker = o.worker;
  if (worker.empty()) {
    const fs::path local = tsmpc::proc::sibling_program("tsmpc-mpc-worker");
    worker = fs::exists(local) ? local.string() : std::string("tsmpc-mpc-worker");
  }
  char period[32];
  std::snprintf(period, sizeof period, "%.9g", mode == "realtime" ? period_s : 0.0);
  tsmpc::proc::Options po;
  po.argv = {worker, "--region", std::to_string(o.region), "--tuning", o.tuning, "--system",
             o.system, "--domain", std::to_string(o.domain), "--mode", mode, "--period",
             period, "--strength", std::to_string(strength), "--controller-id", id,
             "--takeover", "--startup-timeout", "30"};
  if (o.allow_foreign) po.argv.push_back("--allow-foreign-tuning");
  for (const auto& a : tdds::security_arguments(o.trust)) po.argv.push_back(a);
  po.search_path = true;
  po.out = tsmpc::proc::Stream::file(log, /*append=*/true);
  po.err = tsmpc::proc::Stream::to_stdout();
  po.group = tsmpc::proc::Group::own_session;
  return tsmpc::proc::Child::spawn(po);
}

// Follows the handover to worker `id` (GRANT, the blender's controller_change, RETIRED) until the
// blender uses it and the old owner retired (or 3 s passed), the worker exits, or the timeout.
int await_takeover(Bus& bus, tsmpc::proc::Child& child, const SwapOptions& o, const std::string& id,
                   const std::string& log) {
  bool granted = false, changed = false, retired = false;
  std::optional<Clock::time_point> changed_at;
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.timeout_s));
  while (Clock::now() < until) {
    bus.w.wait(100ms);
    bus.drain();
    for (const auto& r : bus.others) {
      if (r.kind() == msg::AdminKind::ADMIN_GRANT && r.peer() == id && !granted) {
        granted = true;
        std::printf("tsmpcctl: region %d: %s grants from step %u\n", o.region, r.controller_id().c_str(), r.step());
      }
      if (r.kind() == msg::AdminKind::ADMIN_RETIRED && r.peer() == id && !retired) {
        retired = true;
        std::printf("tsmpcctl: region %d: %s answered its last step %u and exits\n", o.region,
                    r.controller_id().c_str(), r.last_step());
      }
    }
    bus.others.clear();
    for (const auto& e : bus.changes) {
      if (!changed && e.region() == o.region && e.to_controller() == id) {
        changed = true;
        changed_at = Clock::now();
        std::printf("tsmpcctl: region %d: %s -> %s from step %u\n", o.region, e.from_controller().c_str(), id.c_str(),
                    e.step());
      }
    }
    bus.changes.clear();
    std::fflush(stdout);
    if (changed && (retired || Clock::now() - *changed_at > 3s)) return to_int(ExitCode::ok);
    if (const auto e = child.try_wait()) {
      std::fprintf(stderr, "tsmpcctl: the new worker exited (%s %d) before taking over; see %s\n",
                   e->signaled ? "signal" : "code", e->value, log.c_str());
      return to_int(ExitCode::failure);
    }
  }
  std::fprintf(stderr, "tsmpcctl: region %d: no takeover by %s within %.0f s%s\n", o.region, id.c_str(), o.timeout_s,
               granted ? " (granted, but the blender never used it)" : "");
  if (!granted) child.signal(SIGTERM);  // leave the deployment as it was
  return to_int(ExitCode::failure);
}

int cmd_swap(const SwapOptions& o) {
  try {  // the worker would refuse it too, after the discovery: say it now
    tsmpc::control::load_tuning_file(o.tuning, tsmpc::control::load_system_config(o.system), o.allow_foreign);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpcctl: %s\n", e.what());
    return to_int(ExitCode::bad_input);
  }
  Bus bus(o.domain, o.trust);
  if (bus.discover(3000ms) <= 0) {
    std::fprintf(stderr, "tsmpcctl: nothing answers on domain %d (no worker or blender running?)\n", o.domain);
    return to_int(ExitCode::failure);
  }
  for (auto until = Clock::now() + 3s; !bus.info && Clock::now() < until;) {
    bus.w.wait(100ms);
    bus.drain();
  }
  if (!bus.info) {
    std::fprintf(stderr, "tsmpcctl: no run information on domain %d (is the plant running?)\n", o.domain);
    return to_int(ExitCode::failure);
  }
  if (o.region > static_cast<int>(bus.info->vertices())) {
    std::fprintf(stderr, "tsmpcctl: --region %d: the running model has %u regions (1..%u)\n", o.region,
                 bus.info->vertices(), bus.info->vertices());
    return to_int(ExitCode::bad_input);
  }
  const auto reg = region_status(bus, o.region);
  if (!reg) {
    std::fprintf(stderr, "tsmpcctl: no controller of region %d answers on domain %d\n", o.region, o.domain);
    return to_int(ExitCode::failure);
  }
  int max_strength = 0;
  for (const auto& w : reg->workers) max_strength = std::max(max_strength, static_cast<int>(w.strength()));
  const int strength = o.strength >= 0 ? o.strength : max_strength + 10;
  if (strength <= max_strength) {
    std::fprintf(stderr, "tsmpcctl: --strength %d must exceed region %d's strongest controller (%d)\n", strength,
                 o.region, max_strength);
    return to_int(ExitCode::bad_input);
  }
  const std::string mode = bus.info->mode().to_string();
  // The new worker joins the plant's deployment: joining is what the operator asked for.
  const std::optional<std::string> deployment = plant_deployment(bus);
  if (!deployment) {
    std::fprintf(stderr, "tsmpcctl: the RunInfo writer on domain %d does not announce itself as a tsmpc plant: "
                         "not starting a worker its blender would not obey\n", o.domain);
    return to_int(ExitCode::failure);
  }
  ::setenv("TSMPC_DEPLOYMENT", deployment->c_str(), 1);  // for the worker it starts (its own participant exists)
  std::printf("tsmpcctl: joining deployment '%s' of the running plant\n", deployment->c_str());
  const std::string id = o.controller_id.empty()
                             ? fs::path(o.tuning).stem().string() + "-r" + std::to_string(o.region) + "-" +
                                   std::to_string(::getpid())
                             : o.controller_id;
  const std::string log = o.log.empty() ? (fs::temp_directory_path() / ("tsmpcctl-" + id + ".log")).string() : o.log;
  tsmpc::proc::Child child;
  try {
    child = start_worker(o, id, mode, bus.info->period(), strength, log);
  } catch (const tsmpc::proc::SpawnError& e) {
    std::fprintf(stderr, "tsmpcctl: cannot start the worker: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
  struct Detach {
    tsmpc::proc::Child& c;
    ~Detach() { c.detach(); }
  } detach{child};
  std::printf("tsmpcctl: region %d: started %s (pid %d, strength %d, %s), log %s\n", o.region, id.c_str(),
              static_cast<int>(child.pid()), strength, mode.c_str(), log.c_str());
  std::fflush(stdout);
  return await_takeover(bus, child, o, id, log);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tsmpcctl: status and live controller swap of a running tsmpc deployment (docs/operations.md)"};
  app.require_subcommand(1);
  int status_domain = 0;
  tdds::qos::TrustSettings status_trust;
  auto* st = app.add_subcommand("status", "Per region: active controller, strength, method, Nc/Np/lambda, last step");
  st->add_option("--domain", status_domain, "DDS domain")
      ->check(CLI::Range(0, 232))
      ->envname(tdds::environment_variable("--domain"))
      ->capture_default_str();
  tdds::add_participant_options(*st, status_trust);
  SwapOptions so;
  auto* sw = app.add_subcommand("swap", "Replace region N's controller at a step boundary (new worker, new tuning)");
  sw->add_option("--region", so.region, "Region 1..V (V: the running model's vertices, from its RunInfo)")
      ->required()
      ->check(CLI::Range(1, tsmpc::deploy::kMaxRegions));
  sw->add_option("--tuning", so.tuning, "Tuning file of the new controller")->required()->check(CLI::ExistingFile);
  sw->add_option("--domain", so.domain, "DDS domain")
      ->check(CLI::Range(0, 232))
      ->envname(tdds::environment_variable("--domain"))
      ->capture_default_str();
  tdds::add_participant_options(*sw, so.trust);
  sw->add_option("--system", so.system, "System configuration of the deployment")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  sw->add_option("--strength", so.strength, "Ownership strength (default: region's strongest + 10)");
  sw->add_flag("--allow-foreign-tuning", so.allow_foreign, "Use a tuning file derived for another configuration than --system");
  sw->add_option("--controller-id", so.controller_id, "Controller id (default <tuning stem>-r<N>-<pid>)");
  sw->add_option("--log", so.log, "Output of the new worker (default $TMPDIR/tsmpcctl-<id>.log)");
  sw->add_option("--worker", so.worker, "mpc-worker executable (default: next to tsmpcctl, else PATH)");
  sw->add_option("--timeout", so.timeout_s, "Seconds to wait for the takeover")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }
  try {
    if (*st) return cmd_status(status_domain, status_trust);
    return cmd_swap(so);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpcctl: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
}
