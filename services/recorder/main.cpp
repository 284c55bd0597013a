// tsmpc-recorder: subscribes to every topic and writes the run to SQLite through the recording
// library (recording::RunWriter: push() only enqueues, a background thread commits batches), so
// the DDS threads and the loop are never slowed down by the database. It takes samples in
// batches (at most one wake-up per --batch-ms, the samples wait in the KEEP_ALL reader
// histories meanwhile): waking for each of the ~7 samples of a step cost the loop CPU on 2 cores.
// After the plant's stop event it drains until it holds every sample up to the announced step
// count, every loop writer is gone (nothing more can come) or the drain timeout, and reports
// completeness. End-of-run summary with common/metrics.
#include <array>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "service_util.hpp"

#include "metrics/indexes.hpp"
#include "recording/run_db.hpp"

namespace tdds = tsmpc::dds;
namespace control = tsmpc::control;
namespace qp = tsmpc::qp;
namespace recording = tsmpc::recording;
using namespace tsmpc::svc;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

// Final tracking error, rise/settling time and overshoot per axis (over the last reference
// segment) and the QP solve time median/p99, all from common/metrics.
void log_summary(spdlog::logger& log, const std::vector<std::array<double, 3>>& y,
                 const std::vector<std::array<double, 3>>& ydes, std::vector<double> solve_us, double Ts,
                 uint64_t n_state) {
  if (y.empty() || n_state == 0) return;
  const char* axis[3] = {"phi", "theta", "psi"};
  const std::size_t last = y.size() - 1;
  std::string err;
  for (int i = 0; i < 3; ++i) err += fmt::format(" {} {:.3e}", axis[i], ydes[last][i] - y[last][i]);
  log.info("final tracking error (y_des - y at step {}):{} rad", last, err);
  for (int i = 0; i < 3; ++i) {
    // Last reference segment: from the last change of y_des_i; indexes need every step of it.
    std::size_t from = last;
    while (from > 0 && ydes[from - 1][i] == ydes[last][i]) --from;
    std::vector<double> seg;
    bool gap = false;
    for (std::size_t k = from; k <= last; ++k) {
      gap = gap || std::isnan(y[k][i]);
      seg.push_back(y[k][i]);
    }
    const double y0 = from > 0 && !std::isnan(y[from - 1][i]) ? y[from - 1][i] : seg.front();
    if (gap || seg.size() < 2 || !(Ts > 0) || ydes[last][i] == y0) {
      log.info("{}: step indexes not computed ({})", axis[i], gap ? "missing states" : "no step in the segment");
      continue;
    }
    try {
      const auto si = tsmpc::metrics::step_indexes(seg, Ts, y0, ydes[last][i]);
      log.info("{}: RT {:.3f} s{}, ST {:.3f} s{}, OV {:.2f} %, static error {:.3e} (step at {:.3f} s)", axis[i],
               si.rise_time, si.rose ? "" : " (never rose)", si.settling_time, si.settled ? "" : " (not settled)",
               si.overshoot_pct, si.static_error, static_cast<double>(from) * Ts);
    } catch (const std::exception& e) {
      log.info("{}: step indexes not computed ({})", axis[i], e.what());
    }
  }
  if (!solve_us.empty()) {
    const auto sm = tsmpc::metrics::summarize(solve_us);
    log.info("QP solve time: median {:.1f} us, p99 {:.1f} us, max {:.1f} us over {} solves", sm.median, sm.p99, sm.max,
             sm.n);
  }
}

}  // namespace

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-recorder: records every topic of a run into a SQLite run database"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string db_path = "tsmpc-runs.db";
  int expect_workers = 4;
  double drain_s = 5.0;
  int batch_ms = 10;
  app.add_option("--db", db_path, "Run database (SQLite, created if missing; runs are appended)")->capture_default_str();
  app.add_option("--expect-workers", expect_workers, "LocalControl writers to wait for at start-up")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_option("--drain-timeout", drain_s, "Seconds to wait for the last samples after the stop event")
      ->check(CLI::Range(0.0, 600.0))
      ->capture_default_str();
  app.add_option("--batch-ms", batch_ms, "Take samples at most once per this many ms (0 = on every sample)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    tdds::ServiceContext ctx("recorder", o, sig);
    const Mode mode = ctx.mode();
    auto part = ctx.participant();
    const auto rq = [](fdds::DataReaderQos q) { return tdds::qos::recorder_reader(std::move(q)); };
    // Realtime period is unknown until RunInfo; deadlines are the loop's business, not ours.
    const tdds::Period none{0};
    tdds::Reader<msg::PlantState> states(part, rq(tdds::qos::plant_state_reader(mode, none)));
    tdds::Reader<msg::Membership> mems(part, rq(tdds::qos::membership_reader(mode, none)));
    tdds::Reader<msg::LocalControl> locals(part, rq(tdds::qos::local_control_reader(mode, none)));
    tdds::Reader<msg::Command> cmds(part, rq(tdds::qos::command_reader(mode, none)));
    tdds::Reader<msg::ControllerConfig> configs(part, tdds::qos::controller_config_reader());
    tdds::Reader<msg::RunEvent> events(part, rq(tdds::qos::run_event_reader()));
    tdds::Reader<msg::RunEvent> diagnostics(part, rq(tdds::qos::run_event_reader()), tdds::topic::run_diagnostic);
    tdds::Reader<msg::RunInfo> infos(part, tdds::qos::run_info_reader());

    recording::RunWriter db(db_path);
    ctx.log().info("domain {}, mode {}, recording to {}", o.domain, tdds::to_string(mode), db_path);

    // Start-up: the loop writers matched and the plant's RunInfo received.
    // The workers' configurations are durable but arrive on their own schedule; a short run can end
    // before a late one is delivered, so they are collected here, before the recorder says ready.
    std::optional<msg::RunInfo> info;
    std::vector<msg::ControllerConfig> early_configs;
    std::array<bool, 256> config_region{};
    int config_regions = 0;
    const auto sm = fdds::StatusMask::subscription_matched();
    infos.condition(fdds::StatusMask::data_available());
    configs.condition(fdds::StatusMask::data_available());
    if (!ctx.wait_until(
            [&] {
              msg::RunInfo ri;
              while (infos.take(ri)) info = ri;
              msg::ControllerConfig cc;
              while (configs.take(cc)) {
                if (tdds::region_in_range(cc.region()) && !config_region[cc.region()]) ++config_regions;
                config_region[cc.region()] = true;
                early_configs.push_back(cc);
              }
              return info && states.matched() >= 1 && mems.matched() >= 1 && locals.matched() >= expect_workers &&
                     cmds.matched() >= 1 && config_regions >= expect_workers;
            },
            {&infos.condition(), &configs.condition(), &states.condition(sm), &mems.condition(sm), &locals.condition(sm),
             &cmds.condition(sm)},
            seconds(o.startup_timeout_s))) {
      if (sig.requested()) return 0;
      ctx.log().error("start-up timeout: run info {}, plant {}, estimator {}, workers {}/{}, blender {}, configs {}/{}",
                      info ? "yes" : "no", states.matched(), mems.matched(), locals.matched(), expect_workers,
                      cmds.matched(), config_regions, expect_workers);
      return 3;
    }
    ctx.set_run_id(info->run_id().to_string());
    recording::RunInfo ri;
    ri.run_id = info->run_id().to_string();
    ri.started_at = info->started_at().to_string();
    ri.mode = info->mode().to_string();
    ri.scenario = info->scenario().to_string();
    ri.config_json = info->config_json().to_string();
    db.begin_run(ri);
    for (auto* c : {&states.condition(), &mems.condition(), &locals.condition(), &cmds.condition(),
                    &configs.condition(), &events.condition(), &diagnostics.condition()})
      c->set_enabled_statuses(fdds::StatusMask::data_available());
    ctx.ready("recording run " + ri.run_id + " to " + db_path);
    ctx.log().info("recording run {} ({} steps)", ri.run_id, info->steps());

    tdds::Waiter w;
    w.attach(sig.guard());
    for (auto* c : {&states.condition(), &mems.condition(), &locals.condition(), &cmds.condition(),
                    &configs.condition(), &events.condition(), &diagnostics.condition()})
      w.attach(*c);

    tdds::Waiter pause;  // batching: only the shutdown guard
    pause.attach(sig.guard());
    // Summary inputs (one concept, one place: common/metrics).
    std::vector<std::array<double, 3>> y_by_step, ydes_by_step;  // index = step
    std::vector<double> solve_us;
    uint64_t n_state = 0, n_mem = 0, n_local = 0, n_cmd = 0, n_event = 0;
    int64_t last_step = -1;
    std::optional<uint32_t> stop_steps;
    std::optional<Clock::time_point> drain_until;
    bool drained_after_gone = false;
    const std::string& run = ri.run_id;
    auto own_run = [&](const std::string& id, const char* topic, uint32_t step) {
      if (id == run) return true;
      ctx.refuse(topic, step, "run id '" + id + "' is not the recorded run " + run);
      return false;
    };
    auto refuse_row = [&](const char* topic, uint32_t step, const std::string& why) {
      ctx.refuse(topic, step, why);  // published as an event; recorded when it comes back
    };
    auto record_config = [&](const msg::ControllerConfig& cc) {
      if (!tdds::region_in_range(cc.region())) {
        refuse_row(tdds::topic::controller_config, 0, "region " + std::to_string(int(cc.region())) + " out of range 1..4");
        return;
      }
      recording::ControllerConfigRow r;
      r.region = cc.region();
      r.controller_id = cc.controller_id().to_string();
      r.method = tdds::to_string(cc.method());
      r.nc = cc.nc();
      r.np = cc.np();
      r.lambda_json = nlohmann::json(cc.lambda()).dump();
      r.strength = cc.strength();
      r.received_step = last_step < 0 ? 0 : last_step;
      db.push(r);
    };
    for (const auto& cc : early_configs) record_config(cc);

    for (;;) {
      if (drain_until)
        w.wait(std::min<Clock::duration>(*drain_until - Clock::now(), std::chrono::milliseconds(50)));
      else
        w.wait_forever();
      if (sig.requested()) break;

      msg::PlantState s;
      while (states.take(s)) {
        if (auto bad = tdds::invalid(s)) { refuse_row(tdds::topic::plant_state, s.step(), *bad); continue; }
        if (!own_run(s.run_id().to_string(), tdds::topic::plant_state, s.step())) continue;
        recording::PlantStateRow r;
        r.step = s.step();
        r.t = s.t();
        r.x = s.x();
        r.u_prev = s.u_prev();
        r.ydes = s.y_des();
        db.push(r);
        ++n_state;
        last_step = std::max<int64_t>(last_step, s.step());
        if (s.step() < 10000000) {
          if (y_by_step.size() <= s.step()) {
            y_by_step.resize(s.step() + 1, {NAN, NAN, NAN});
            ydes_by_step.resize(s.step() + 1, {NAN, NAN, NAN});
          }
          y_by_step[s.step()] = {s.x()[0], s.x()[2], s.x()[4]};
          ydes_by_step[s.step()] = s.y_des();
        }
      }
      msg::Membership m;
      while (mems.take(m)) {
        if (auto bad = tdds::invalid(m)) { refuse_row(tdds::topic::membership, m.step(), *bad); continue; }
        if (!own_run(m.run_id().to_string(), tdds::topic::membership, m.step())) continue;
        recording::MembershipRow r;
        r.step = m.step();
        r.theta1 = m.theta()[0];
        r.theta2 = m.theta()[1];
        r.mu = m.mu();
        r.outside = m.outside();
        db.push(r);
        ++n_mem;
      }
      msg::LocalControl l;
      while (locals.take(l)) {
        if (auto bad = tdds::invalid(l)) { refuse_row(tdds::topic::local_control, l.step(), *bad); continue; }
        if (!own_run(l.run_id().to_string(), tdds::topic::local_control, l.step())) continue;
        recording::LocalControlRow r;
        r.step = l.step();
        r.region = l.region();
        r.controller_id = l.controller_id().to_string();
        r.u = l.u();
        r.du = l.du();
        r.status = l.qp_status();
        r.iterations = static_cast<int>(l.iterations());
        r.solve_us = l.solve_us();
        db.push(r);
        ++n_local;
        solve_us.push_back(l.solve_us());
      }
      msg::Command c;
      while (cmds.take(c)) {
        if (auto bad = tdds::invalid(c)) { refuse_row(tdds::topic::command, c.step(), *bad); continue; }
        if (!own_run(c.run_id().to_string(), tdds::topic::command, c.step())) continue;
        recording::CommandRow r;
        r.step = c.step();
        r.u = c.u();
        r.regions_mask = c.regions_mask();
        r.degraded = c.degraded();
        db.push(r);
        ++n_cmd;
      }
      msg::ControllerConfig cc;
      while (configs.take(cc)) record_config(cc);
      msg::RunEvent e;
      // Diagnostics first: the plant's stop waits until its diagnostics are acked.
      for (;;) {
        const bool diagnostic = diagnostics.take(e);
        if (!diagnostic && !events.take(e)) break;
        if (e.run_id().size() != 0 && e.run_id().to_string() != run) continue;  // another run's event (same domain)
        // An event whose writer's participant is not the service it names is recorded as what
        // it is, and never acted on (admission.hpp).
        const bool genuine = part->announced_as((diagnostic ? diagnostics : events).last_writer(), e.source().to_string());
        recording::EventRow r;
        r.step = e.step();
        r.kind = tdds::to_string(e.kind());
        r.source = genuine ? e.source().to_string() : "foreign:" + e.source().to_string();
        r.text = e.text().to_string();
        if (e.kind() == msg::RunEventKind::EVENT_CONTROLLER_CHANGE)
          r.change = recording::ControllerChange{e.region(), e.from_controller().to_string(),
                                                 e.to_controller().to_string(), e.strength()};
        db.push(r);
        ++n_event;
        if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && genuine && !stop_steps) {
          stop_steps = e.step();
          drain_until = Clock::now() + seconds(drain_s);
          ctx.log().info("stop event: {} steps; draining", *stop_steps);
        }
      }
      if (stop_steps) {
        const uint64_t k = *stop_steps;
        const bool complete = n_state >= k && n_mem >= k && n_cmd >= k && n_local >= k * static_cast<uint64_t>(expect_workers);
        // Every loop writer gone (the services exit after the stop, once their samples are
        // acked): what is not in our histories now will never come.
        const bool writers_gone = states.matched() == 0 && mems.matched() == 0 && locals.matched() == 0 &&
                                  cmds.matched() == 0;
        if (complete || Clock::now() >= *drain_until || (writers_gone && drained_after_gone)) {
          recording::EventRow r;
          r.step = static_cast<uint32_t>(k);
          r.source = "recorder";
          r.kind = complete ? "recording_complete" : "recording_incomplete";
          r.text = nlohmann::json({{"steps", k}, {"states", n_state}, {"memberships", n_mem}, {"local_controls", n_local},
                                   {"commands", n_cmd}, {"expected_local_controls", k * expect_workers},
                                   // Samples of writers the deployment does not expect: not stored (admission.hpp).
                                   {"foreign_samples", {{"plant_state", states.foreign()}, {"membership", mems.foreign()},
                                                        {"local_control", locals.foreign()}, {"command", cmds.foreign()}}},
                                   {"intrusions", ctx.intrusions()},
                                   {"reason", complete ? "complete" : writers_gone ? "writers gone" : "drain timeout"}})
                       .dump();
          db.push(r);
          if (complete)
            ctx.log().info("drained: every sample of the {} steps recorded", k);
          else
            ctx.log().warn("recording incomplete ({}): states {}/{}, memberships {}/{}, local {}/{}, commands {}/{}",
                           writers_gone ? "every loop writer is gone" : "drain timeout", n_state, k, n_mem, k, n_local,
                           k * expect_workers, n_cmd, k);
          break;
        }
        drained_after_gone = writers_gone;  // one more take after they left, then stop
        if (writers_gone) continue;
      }
      if (batch_ms > 0 && !stop_steps) pause.wait(std::chrono::milliseconds(batch_ms));
    }
    const bool ended = stop_steps.has_value();
    if (ended) db.end_run();  // marks complete with ended_at, waits for the commit
    const auto st = db.flush();
    ctx.log().info("{} run {}: {} states, {} memberships, {} local controls, {} commands, {} events; "
                   "{} rows committed in {} batches, {} failed{}",
                   ended ? "recorded" : "interrupted", run, n_state, n_mem, n_local, n_cmd, n_event, st.rows_committed,
                   st.batches, st.rows_failed, st.rows_failed ? " (" + db.last_error() + ")" : std::string());
    if (ended) log_summary(ctx.log(), y_by_step, ydes_by_step, solve_us, info->ts(), n_state);
    ctx.flush();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-recorder: error: %s\n", e.what());
    return 1;
  }
}
