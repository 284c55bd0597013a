// tsmpc-replay: publishes a recorded run on the DDS topics at R times its pace, so the page,
// Foxglove and any DDS tool can watch an old run. A lockstep run's pace is its scenario's (Ts per
// step: its recorded pace is as fast as the machine ran the loop), any other run's as recorded.
//   tsmpc-replay RUN.db [--run ID] [--rate R] [--pace auto|steps|recorded] [--from T] [--loop] [--domain D]
//                [--deployment TOKEN] [--wait-readers N] [--startup-timeout S]
// Each pass is a run of its own, "<original>-replay-<n>" (RunInfo mode "replay"), written by one
// participant per role (plant, estimator, mpc-worker-1..4, blender, and the recorder's loop
// batches for observers: what the topics' readers admit) that announce a deployment token of the replay's own (default "replay-<pid>"): the live
// services of a deployment never act on its samples (they are foreign to them), and readers
// started with TSMPC_DEPLOYMENT=<token> (the bridge, a recorder, a test) take them.
// Exit codes (proc/exit_code.hpp): ok when done (or stopped by SIGINT/SIGTERM); bad_input for bad
// options and an input it cannot read; no_data for a database without runs; startup_timeout when
// no reader came within --startup-timeout; failure for a DDS error.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <vector>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/loop_batch.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/run_events.hpp>
#include <tsmpc/dds/service.hpp>
#include <tsmpc/dds/signals.hpp>

#include "deploy/deployment.hpp"
#include "mcap/replay.hpp"
#include "mcap/run_samples.hpp"
#include "proc/exit_code.hpp"
#include "recording/run_db.hpp"

namespace tdds = tsmpc::dds;
namespace mc = tsmpc::mcap;
namespace msg = tsmpc::msg;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

using tsmpc::ExitCode;

struct Failure {
  ExitCode code;
  std::string message;
};

std::int64_t since(Clock::time_point t0) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count();
}

// One role of the deployment: its participant and the event writers of the events it wrote.
struct Role {
  tdds::ParticipantPtr part;
  std::unique_ptr<tdds::Writer<msg::RunEvent>> events, diagnostics;
  Role(int domain, const std::string& service, tdds::Mode mode, const tdds::qos::TrustSettings& trust)
      : part(tdds::Participant::create(domain, "tsmpc-" + service,
                                       {.lease = tdds::qos::participant_lease(mode),
                                        .announcement = tdds::qos::participant_lease(mode) / 5,
                                        .participant_id = tdds::qos::extra_participant_id(),
                                        .trust = trust})),
        events(std::make_unique<tdds::Writer<msg::RunEvent>>(part, tdds::qos::run_event_writer())),
        diagnostics(std::make_unique<tdds::Writer<msg::RunEvent>>(part, tdds::qos::run_event_writer(),
                                                                  tdds::topic::run_diagnostic)) {}
};

// The writers of every topic, on the participant of the role that writes it. Realtime QoS
// (KEEP_LAST, never blocking): a stalled viewer must not hold the replay's pace.
struct Writers {
  // `regions`: the recorded run's (its RunInfo's vertices), one worker role each.
  Writers(int domain, tdds::Period period, int regions, const std::map<int, int>& strength,
          const tdds::qos::TrustSettings& trust)
      : regions(regions),
        plant(domain, "plant", tdds::Mode::realtime, trust),
        estimator(domain, "estimator", tdds::Mode::realtime, trust),
        blender(domain, "blender", tdds::Mode::realtime, trust),
        recorder(domain, "recorder", tdds::Mode::realtime, trust),
        batches(recorder.part),
        info(plant.part, tdds::qos::run_info_writer()),
        states(plant.part, tdds::qos::plant_state_writer(tdds::Mode::realtime, period, tdds::qos::RealtimeLoop{})),
        memberships(estimator.part, tdds::qos::membership_writer(tdds::Mode::realtime, period, tdds::qos::RealtimeLoop{})),
        commands(blender.part, tdds::qos::command_writer(tdds::Mode::realtime, period, tdds::qos::RealtimeLoop{})) {
    for (int r = 1; r <= regions; ++r) {
      const auto s = strength.find(r);
      auto& w = workers.emplace_back(std::make_unique<Role>(domain, "mpc-worker-" + std::to_string(r), tdds::Mode::realtime, trust));
      locals.push_back(std::make_unique<tdds::Writer<msg::LocalControl>>(
          w->part, tdds::qos::local_control_writer(tdds::Mode::realtime, period, tdds::qos::RealtimeLoop{},
                                                   s != strength.end() ? s->second : 10)));
      configs.push_back(std::make_unique<tdds::Writer<msg::ControllerConfig>>(w->part, tdds::qos::controller_config_writer()));
    }
  }
  // The role whose service wrote an event (its source); the plant's for the others.
  Role& role_of(const std::string& source) {
    if (source == "estimator") return estimator;
    if (source == "blender") return blender;
    for (int r = 1; r <= regions; ++r)
      if (source == "mpc-worker-" + std::to_string(r)) return *workers[static_cast<std::size_t>(r - 1)];
    return plant;
  }
  bool write(const msg::RunEvent& e) {
    auto& role = role_of(e.source().to_string());
    return (tdds::is_diagnostic(e.kind()) ? role.diagnostics : role.events)->write(e);
  }
  bool write(const msg::PlantState& s) { return states.write(s); }
  bool write(const msg::Membership& s) { return memberships.write(s); }
  bool write(const msg::Command& s) { return commands.write(s); }
  bool write(const msg::LocalControl& s) {
    const int r = s.region();
    if (r < 1 || r > regions) return false;
    return locals[static_cast<std::size_t>(r - 1)]->write(s);
  }
  bool write(const msg::ControllerConfig& s) {
    const int r = s.region();
    if (r < 1 || r > regions) return false;
    return configs[static_cast<std::size_t>(r - 1)]->write(s);
  }
  // Bounded: every matched reliable reader has what was written.
  void wait_acked(std::chrono::milliseconds t) {
    info.wait_acked(t);
    states.wait_acked(t);
    memberships.wait_acked(t);
    commands.wait_acked(t);
    for (auto& w : locals) w->wait_acked(t);
    for (auto* r : {&plant, &estimator, &blender, &recorder}) r->events->wait_acked(t), r->diagnostics->wait_acked(t);
    for (auto& r : workers) r->events->wait_acked(t), r->diagnostics->wait_acked(t);
  }

  int regions;
  Role plant, estimator, blender, recorder;
  tdds::LoopBatchWriter batches;  // what the bridge reads of the loop topics
  tdds::EventWatcher ready{plant.part};  // --wait-for's READY events
  std::vector<std::unique_ptr<Role>> workers;
  tdds::Writer<msg::RunInfo> info;
  tdds::Writer<msg::PlantState> states;
  tdds::Writer<msg::Membership> memberships;
  tdds::Writer<msg::Command> commands;
  std::vector<std::unique_ptr<tdds::Writer<msg::LocalControl>>> locals;
  std::vector<std::unique_ptr<tdds::Writer<msg::ControllerConfig>>> configs;
};

struct Options {
  std::string db, run_id, deployment;
  tdds::qos::TrustSettings trust;  // DDS Security and exposure; its deployment is `deployment`
  double rate = 1.0, from = 0.0, startup_timeout = 30.0;
  std::string pace = "auto";  // steps for a lockstep run, else recorded
  bool loop = false;
  int domain = 0, wait_readers = 0;
  std::vector<std::string> wait_for;  // services of the deployment whose READY a pass waits for
};

// The run to replay: run_id, or the last one; Failure no_data when there is none or it is unknown.
std::string pick_run(const tsmpc::recording::RunReader& reader, const Options& o) {
  const auto runs = reader.runs();
  if (runs.empty()) throw Failure{ExitCode::no_data, o.db + ": no runs recorded"};
  if (o.run_id.empty()) return runs.back().run_id;
  if (std::none_of(runs.begin(), runs.end(), [&](const auto& r) { return r.run_id == o.run_id; })) {
    std::string ids;
    for (const auto& r : runs) ids += (ids.empty() ? "" : ", ") + r.run_id;
    throw Failure{ExitCode::no_data, o.db + ": no run '" + o.run_id + "' (runs: " + ids + ")"};
  }
  return o.run_id;
}

// Per region: the strongest controller of the run.
std::map<int, int> strongest(const mc::RunSamples& run) {
  std::map<int, int> strength;
  for (const auto& s : run.samples)
    if (const auto* c = std::get_if<msg::ControllerConfig>(&s.sample))
      strength[c->region()] = std::max(strength.count(c->region()) ? strength[c->region()] : c->strength(), c->strength());
  return strength;
}

// Until every loop topic has N readers (VOLATILE samples written before a match are lost): its
// writer's, and the loop batches' (an observer such as the bridge reads every loop topic there),
// and every --wait-for service is READY. False when a stop signal came; Failure startup_timeout
// when they did not come in time.
bool wait_for_readers(Writers& w, tdds::ShutdownSignal& sig, const Options& o) {
  const auto until =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.startup_timeout));
  tdds::Waiter matched;
  matched.attach(sig.guard());
  std::vector<fdds::StatusCondition*> conds{&w.states.condition(fdds::StatusMask::publication_matched()),
                                            &w.memberships.condition(fdds::StatusMask::publication_matched()),
                                            &w.commands.condition(fdds::StatusMask::publication_matched())};
  for (auto& l : w.locals) conds.push_back(&l->condition(fdds::StatusMask::publication_matched()));
  conds.push_back(&w.batches.matched_condition());
  for (auto* c : conds) matched.attach(*c);
  const auto fewest = [&] {
    int n = std::min({w.states.matched(), w.memberships.matched(), w.commands.matched()});
    for (auto& l : w.locals) n = std::min(n, l->matched());
    return n + w.batches.matched();
  };
  // --wait-for: READY events of those services, from their own participants of our deployment
  // (dds/run_events.hpp). A bridge's READY says that a batch reached it, so the batches from then
  // on do: a matched writer's side proves nothing to its best-effort reader (qos::loop_batch_reader).
  matched.attach(w.ready.condition());
  const auto missing = [&] {
    w.ready.poll();
    return w.ready.missing(o.wait_for);
  };
  while ((fewest() < o.wait_readers || !missing().empty()) && !sig.requested() && Clock::now() < until) {
    w.batches.greet();  // and again every kGreetingRepeat while a bridge waits for it
    matched.wait(std::min<Clock::duration>(until - Clock::now(), tdds::LoopBatchWriter::kGreetingRepeat));
    for (auto* c : conds) tdds::consume_matched_status(*c);
  }
  if (sig.requested()) return false;
  if (fewest() < o.wait_readers)
    throw Failure{ExitCode::startup_timeout, std::to_string(fewest()) + " of " + std::to_string(o.wait_readers) +
                                                 " readers on every loop topic within " +
                                                 std::to_string(o.startup_timeout) + " s"};
  if (const std::string m = missing(); !m.empty())
    throw Failure{ExitCode::startup_timeout, "not ready within " + std::to_string(o.startup_timeout) + " s:" + m};
  return true;
}

// The loop samples also go out in batches, as the recorder's do (at most one per kBatchPeriod):
// a batch is sent before a wait that would hold it longer.
constexpr auto kBatchPeriod = std::chrono::milliseconds(10);

std::int64_t epoch_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// One pass as run `id`, paced by the plan; progress every tenth on stderr, the achieved pace on
// stdout. Returns the writes that failed.
std::size_t play_pass(Writers& w, const mc::RunSamples& run, const mc::ReplayPlan& plan, const std::string& id,
                      int pass, tdds::ShutdownSignal& sig, tdds::Waiter& pause, double rate) {
  std::size_t write_failures = 0;
  msg::RunInfo info = run.info;
  info.run_id(id);
  info.mode("replay");
  std::vector<std::int64_t> recorded, due, actual;
  const auto t0 = Clock::now();
  if (!w.info.write(info)) ++write_failures;
  auto& batcher = w.batches.batcher();
  batcher.begin(id);
  bool viewed = w.batches.greet();
  auto batch_sent = t0;
  const std::size_t n = plan.order.size();
  std::size_t next_report = n / 10;
  for (std::size_t i = 0; i < n && !sig.requested(); ++i) {
    const auto& s = run.samples[plan.order[i]];
    const auto at = t0 + std::chrono::nanoseconds(plan.due_ns[i]);
    if (const auto now = Clock::now(); at - now >= kBatchPeriod || now - batch_sent >= kBatchPeriod) {
      write_failures += w.batches.send();
      viewed = w.batches.greet();
      batch_sent = now;
    }
    while (!sig.requested() && Clock::now() < at) pause.wait(at - Clock::now());
    if (sig.requested()) break;
    const bool ok = std::visit(
        [&](auto m) {
          m.run_id(id);
          if constexpr (requires { batcher.add(m, msg::SampleTimes{}); }) {
            if (viewed) {
              const auto now = epoch_ns();
              batcher.add(m, tdds::sample_times(now, now));
            }
          }
          return w.write(m);
        },
        s.sample);
    actual.push_back(since(t0));
    if (!ok) ++write_failures;
    recorded.push_back(plan.at_ns[i]);
    due.push_back(plan.due_ns[i]);
    if (i + 1 >= next_report && n >= 10) {
      std::fprintf(stderr, "tsmpc-replay: pass %d: %ld %%\n", pass,
                   std::lround(100.0 * static_cast<double>(i + 1) / static_cast<double>(n)));
      next_report += n / 10;
    }
  }
  if (viewed) write_failures += w.batches.send(/*last=*/true);
  const auto st = mc::pace_stats(recorded, due, actual);
  std::printf("pass %d (%s): %zu samples, %.3f s recorded in %.3f s: achieved rate %.4f (target %g, %+.3f %%), "
              "lateness median %.3f ms, p99 %.3f ms, max %.3f ms%s\n",
              pass, id.c_str(), st.samples, st.recorded_s, st.wall_s, st.achieved_rate, rate,
              st.achieved_rate > 0 ? (st.achieved_rate / rate - 1.0) * 100.0 : 0.0, st.lateness_median_ms,
              st.lateness_p99_ms, st.lateness_max_ms, sig.requested() ? " (stopped)" : "");
  std::fflush(stdout);
  return write_failures;
}

int replay(Options o, tdds::ShutdownSignal& sig) {
  if (o.deployment.empty()) o.deployment = "replay-" + std::to_string(::getpid());
  o.trust.deployment = o.deployment;  // what our participants announce (admission.hpp)

  std::optional<tsmpc::recording::RunReader> reader;
  try {
    reader.emplace(o.db);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  const std::string run_id = pick_run(*reader, o);
  mc::RunSamples run;
  mc::ReplayPlan plan;
  try {
    run = mc::run_samples(*reader, run_id);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  try {
    const bool steps = o.pace == "steps" || (o.pace == "auto" && run.info.mode() == "lockstep");
    plan = mc::plan_replay(run, o.rate, o.from, steps ? mc::Pace::steps : mc::Pace::recorded);
  } catch (const std::invalid_argument& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  for (const auto& why : run.left_out) std::fprintf(stderr, "tsmpc-replay: warning: not replayed: %s\n", why.c_str());

  const auto period =
      std::chrono::duration_cast<tdds::Period>(std::chrono::duration<double>(std::max(run.ts / o.rate, 1e-3)));
  Writers w(o.domain, period, static_cast<int>(run.info.vertices()), strongest(run), o.trust);
  tdds::Waiter pause;  // pacing waits end at once on SIGINT/SIGTERM
  pause.attach(sig.guard());
  std::fprintf(stderr, "tsmpc-replay: run %s of %s (%zu samples, %zu with recorded times) on domain %d, "
                       "deployment %s, rate %g, from %g s%s\n",
               run_id.c_str(), o.db.c_str(), plan.order.size(), run.recorded, o.domain, o.deployment.c_str(), o.rate,
               o.from, o.loop ? ", looping" : "");

  std::size_t write_failures = 0;
  for (int pass = 1; !sig.requested(); ++pass) {
    if ((o.wait_readers > 0 || !o.wait_for.empty()) && !wait_for_readers(w, sig, o)) break;
    write_failures += play_pass(w, run, plan, run_id + "-replay-" + std::to_string(pass), pass, sig, pause, o.rate);
    if (!o.loop) break;
  }
  w.wait_acked(std::chrono::milliseconds(2000));
  if (write_failures) std::fprintf(stderr, "tsmpc-replay: warning: %zu writes failed\n", write_failures);
  return to_int(ExitCode::ok);
}

}  // namespace

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-replay: publishes a recorded run on the DDS topics at R times its recorded pace"};
  Options o;
  app.add_option("db", o.db, "run database")->required();
  app.add_option("--run", o.run_id, "run id (default: the last run)");
  app.add_option("--rate", o.rate, "R: times the run's pace (> 0)")->capture_default_str();
  app.add_option("--pace", o.pace, "the run's pace: steps (Ts per step), recorded (as received), auto (steps for "
                                   "a lockstep run, else recorded)")
      ->check(CLI::IsMember({"auto", "steps", "recorded"}))
      ->capture_default_str();
  app.add_option("--from", o.from, "start T seconds into the run")->capture_default_str();
  app.add_flag("--loop", o.loop, "start again at --from after the end (until SIGINT/SIGTERM)");
  app.add_option("--domain", o.domain, "DDS domain (default: TSMPC_DOMAIN, as the launch)")
      ->check(CLI::Range(0, 232))
      ->envname(tdds::environment_variable("--domain"))
      ->capture_default_str();
  // Its own token, never the environment's: a live deployment must not act on a replay.
  app.add_option("--deployment", o.deployment, "deployment token the replay announces (default replay-<pid>)");
  tdds::add_security_options(app, o.trust);
  app.add_option("--wait-readers", o.wait_readers, "wait for N readers on every loop topic before each pass")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  app.add_option("--wait-for", o.wait_for,
                 "also wait for the READY of these services of the replay's deployment before each pass "
                 "(comma-separated; e.g. bridge: its READY says the replay's batches reach it)")
      ->delimiter(',');
  app.add_option("--startup-timeout", o.startup_timeout, "seconds to wait for them")
      ->check(CLI::Range(0.0, 3600.0))->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }
  try {
    return replay(o, sig);
  } catch (const Failure& f) {
    std::fprintf(stderr, "tsmpc-replay: error: %s\n", f.message.c_str());
    return to_int(f.code);
  } catch (const tdds::DdsError& e) {
    std::fprintf(stderr, "tsmpc-replay: DDS error: %s\n", e.what());
    return to_int(ExitCode::failure);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-replay: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
}
