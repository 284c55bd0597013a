// tsmpc-mpc-worker --region N: one local MPC of the core (control::LocalMpc). A pure function of
// each PlantState sample (apart from the QP warm start, which does not change the solution).
//
// Live swap and hot standby (docs/operations.md):
// - every worker answers every state it may answer; EXCLUSIVE ownership of the LocalControl
//   instance (region) makes readers deliver only the strongest live writer's samples;
// - `--takeover` joins a running loop: the worker asks the region's owner for a step boundary
//   (AdminRequest HANDOVER), answers nothing before the owner's GRANT{step s}, then answers every
//   step >= s; the old owner answers every step < s, then exits (AdminReply RETIRED). The sets of
//   steps are disjoint, so no step is missing or answered twice, in lockstep and in realtime.
//   The request goes out only once the joiner holds a state k0: a reader matched on its own side
//   can still be unknown to the plant's writer, and a VOLATILE state written before the writer
//   matched never arrives (seen under load: the loop stalled at s). Holding k0 proves every later
//   state arrives, so the owner grants s = max(its last answer + 2, k0);
// - a standby (lower --strength) answers every step too and, on the blender's RESEND request
//   (lockstep: the owner died while the blender waited for step k), writes its answer to k again,
//   which readers now accept since the dead owner lost the instance.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <deque>
#include <mutex>
#include <set>
#include <sstream>

#include "service_util.hpp"

#include "control/mpc.hpp"

namespace tdds = tsmpc::dds;
namespace control = tsmpc::control;
namespace qp = tsmpc::qp;
using namespace tsmpc::svc;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

msg::Method method_of(const std::string& m) {
  if (m == "analytical") return msg::Method::METHOD_ANALYTICAL;
  if (m == "manual") return msg::Method::METHOD_MANUAL;
  return msg::Method::METHOD_METAHEURISTIC;  // pso, gwo, ...
}


constexpr std::size_t kKeep = 64;     // answers kept for RESEND, states held while joining
constexpr int kPrimaryStrength = 10;  // the default --strength

}  // namespace

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-mpc-worker: one local MPC of the TSMPC, answers every plant state with a local control"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path, tuning_path, controller_id;
  int region = 0, strength = kPrimaryStrength, expect_readers = 2;
  bool takeover = false;
  double takeover_timeout_s = 5.0;
  app.add_option("--system", system_path, "System configuration (YAML)")->required()->check(CLI::ExistingFile);
  app.add_option("--region", region, "Region 1..4 (OA1..OA4)")->required()->check(CLI::Range(1, 4));
  app.add_option("--tuning", tuning_path, "Tuning file (tsmpc-tune output); default: the system file's tuning")
      ->check(CLI::ExistingFile);
  app.add_option("--strength", strength, "Ownership strength of the LocalControl writer (higher wins)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  app.add_option("--controller-id", controller_id, "Controller id (default: <method>-r<region>-<pid>)");
  app.add_option("--expect-readers", expect_readers, "LocalControl readers to wait for (blender, recorder)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_flag("--takeover", takeover,
               "Join a running loop: ask the region's owner for a step boundary and answer from it on");
  app.add_option("--takeover-timeout", takeover_timeout_s,
                 "--takeover: seconds to wait for the owner's grant before taking over alone")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    control::SystemConfig cfg = load_system(system_path);
    if (!tuning_path.empty()) cfg.tuning = control::load_tuning_file(tuning_path);
    const control::RegionTuning& tuning = cfg.tuning.regions[static_cast<std::size_t>(region - 1)];
    if (controller_id.empty())
      controller_id = cfg.tuning.method + "-r" + std::to_string(region) + "-" + std::to_string(::getpid());
    control::LocalMpc mpc(control::make_local_problem(cfg, tuning), cfg.qp);  // configure (not real-time)
    mpc.activate();

    const std::string name = "mpc-worker-" + std::to_string(region);
    // A second worker of the region (standby, takeover) must not share the primary's ports.
    if (o.participant_id < 0 && (takeover || strength != kPrimaryStrength))
      o.participant_id = tdds::qos::extra_participant_id();
    tdds::ServiceContext ctx(name, o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(cfg.scenario.Ts));
    auto part = ctx.participant();
    tdds::Reader<msg::PlantState> states(part, tdds::qos::plant_state_reader(ctx.mode(), ctx.period()));
    tdds::Writer<msg::LocalControl> out(part, tdds::qos::local_control_writer(ctx.mode(), ctx.period(), strength));
    tdds::Writer<msg::ControllerConfig> config(part, tdds::qos::controller_config_writer());
    tdds::Reader<msg::RunEvent> events(part, tdds::qos::run_event_reader());
    // Admin topics: reliable and durable like the run events (a request written before a
    // reader matched still reaches it); request ids make every handler idempotent.
    tdds::Reader<msg::AdminRequest> admin_in(part, tdds::qos::run_event_reader());
    tdds::Reader<msg::AdminReply> replies_in(part, tdds::qos::run_event_reader());
    tdds::Writer<msg::AdminReply> admin_out(part, tdds::qos::run_event_writer());
    tdds::Writer<msg::AdminRequest> requests_out(part, tdds::qos::run_event_writer());

    // Every write() is checked: logged (rate-limited), counted, a fault event; never thrown.
    uint64_t write_failures = 0;
    auto checked = [&](bool ok, const char* what, uint32_t step) {
      if (ok) return true;
      ++write_failures;
      if (write_failures <= 20 || write_failures % 1000 == 0)
        ctx.log().error("step {}: {} write() failed [{} failures]", step, what, write_failures);
      ctx.event(msg::RunEventKind::EVENT_FAULT, step, std::string(what) + " write() failed");
      return false;
    };

    const std::vector<double> lambda(tuning.lambda.data(), tuning.lambda.data() + tuning.lambda.size());
    const std::string tuning_file = tuning_path.empty() ? system_path : tuning_path;
    msg::ControllerConfig cc;
    cc.region(static_cast<uint8_t>(region));
    cc.controller_id(controller_id);
    cc.method(method_of(cfg.tuning.method));
    cc.nc(static_cast<uint16_t>(tuning.nc));
    cc.np(static_cast<uint16_t>(tuning.np));
    cc.ts(cfg.scenario.Ts);
    cc.lambda(lambda);
    cc.strength(strength);
    cc.tuning_file(tuning_file);
    checked(config.write(cc), "controller_config", 0);  // durable: the recorder and late joiners get it
    ctx.log().info("region {} controller {} ({}, Nc {}, Np {}), strength {}, domain {}, mode {}{}", region,
                   controller_id, cfg.tuning.method, tuning.nc, tuning.np, strength, o.domain,
                   tdds::to_string(ctx.mode()), takeover ? ", taking over" : "");

    if (!ctx.wait_until([&] { return states.matched() >= 1 && out.matched_in_deployment() >= expect_readers; },
                        {&states.condition(fdds::StatusMask::subscription_matched()), &out.condition(matched_mask())},
                        seconds(o.startup_timeout_s))) {
      if (sig.requested()) return 0;
      ctx.log().error("start-up timeout: plant matched {}, local-control readers {}/{}", states.matched(),
                      out.matched_in_deployment(), expect_readers);
      return 3;
    }

    enum class Role { active, joining, retiring };
    Role role = takeover ? Role::joining : Role::active;
    std::optional<uint32_t> answer_from;   // first step this worker may answer (granted)
    std::optional<uint32_t> retire_at;     // first step of the new owner: answer every step before
    std::optional<uint32_t> last_answered;
    std::string owner;                     // the controller the blender uses for this region
    std::string successor;
    std::deque<msg::PlantState> held;      // joining: states seen before the grant
    std::deque<msg::LocalControl> answers; // the last kKeep answers, for RESEND
    std::set<std::string> handled;         // admin request ids already handled
    uint64_t n_requests = 0;
    const std::string handover_id = controller_id + "-handover";
    std::optional<Clock::time_point> join_deadline;  // joining: set when the request is sent
    bool done = false, retired = false;

    auto ask_handover = [&](uint32_t first_held) {
      msg::AdminRequest rq;
      rq.request_id(handover_id);
      rq.kind(msg::AdminKind::ADMIN_HANDOVER);
      rq.region(static_cast<uint8_t>(region));
      rq.sender(controller_id);
      rq.strength(strength);
      rq.step(first_held);
      checked(requests_out.write(rq), "admin handover request", first_held);
      ++n_requests;
      join_deadline = Clock::now() + seconds(takeover_timeout_s);
      ctx.log().info("asked region {}'s owner for a step boundary (strength {}, holding states from step {})", region,
                     strength, first_held);
    };

    auto role_name = [&]() -> std::string {
      if (role == Role::joining) return "joining";
      if (role == Role::retiring) return "retiring";
      if (owner == controller_id) return "active";
      return owner.empty() ? "ready" : "standby";
    };
    auto reply = [&](msg::AdminKind kind, const std::string& request_id) {
      msg::AdminReply r;
      r.request_id(request_id);
      r.kind(kind);
      r.region(static_cast<uint8_t>(region));
      r.controller_id(controller_id);
      r.source(name);
      r.role(role_name());
      r.strength(strength);
      r.method(method_of(cfg.tuning.method));
      r.nc(static_cast<uint16_t>(tuning.nc));
      r.np(static_cast<uint16_t>(tuning.np));
      r.lambda(lambda);
      r.answered(last_answered.has_value());
      r.last_step(last_answered.value_or(0));
      r.step(retire_at.value_or(answer_from.value_or(0)));
      r.peer(successor);
      r.text(tuning_file);
      checked(admin_out.write(r), "admin reply", last_answered.value_or(0));
    };

    control::LocalControl lc;
    msg::LocalControl m;
    m.region(static_cast<uint8_t>(region));
    m.controller_id(controller_id);
    m.strength(strength);
    uint64_t published = 0, failed = 0, resent = 0;
    auto answer = [&](const msg::PlantState& s) {
      if (!ctx.has_run_id()) ctx.set_run_id(s.run_id().to_string());
      const control::MpcInput in{to_vec<6>(s.x()), to_vec<6>(s.x_prev()), to_vec<3>(s.u_prev()), to_vec<3>(s.y_des())};
      const control::UpdateStatus st = mpc.update(in, lc);
      if (st != control::UpdateStatus::Ok) {
        ++failed;
        ctx.event(msg::RunEventKind::EVENT_FAULT, s.step(),
                  std::string("local MPC: ") + control::to_string(st) + " (" + qp::to_string(lc.qp_status) +
                      "), holding u(k-1)");
      }
      m.run_id(s.run_id());
      m.step(s.step());
      m.u(to_arr<3>(lc.u));
      m.du(to_arr<3>(lc.du));
      m.qp_status(static_cast<int32_t>(lc.qp_status));
      m.iterations(static_cast<uint32_t>(lc.iterations));
      m.solve_us(lc.solve_us);
      checked(out.write(m), "local_control", s.step());
      ++published;
      last_answered = s.step();
      answers.push_back(m);
      if (answers.size() > kKeep) answers.pop_front();
    };
    // One accepted state: answer it, hold it (joining), or retire on the successor's first step.
    auto on_state = [&](const msg::PlantState& s) {
      if (role == Role::joining) {
        held.push_back(s);
        if (held.size() > kKeep) held.pop_front();
        return;
      }
      if (answer_from && s.step() < *answer_from) return;  // the old owner's step
      if (retire_at && s.step() >= *retire_at) {
        retired = true;
        return;
      }
      answer(s);
    };
    auto become_active = [&](uint32_t from, const std::string& why) {
      role = Role::active;
      answer_from = from;
      ctx.log().info("region {}: answering from step {} ({})", region, from, why);
      std::deque<msg::PlantState> h;
      h.swap(held);
      for (const auto& s : h) on_state(s);
    };

    // The states are handled on the receive thread (tdds::DataCallback: one wake-up per state);
    // this thread handles the control plane (grants, admin requests, events, the join timeout).
    // Both run under `lock`.
    std::mutex lock;
    fdds::GuardCondition wake;  // the handler changed something this thread waits on
    StepTracker steps(ctx.mode());
    // Realtime: only the newest state is worth an answer (an older one's period is over and the
    // blender has closed it); answering a backlog only deepens it. The skipped ones are counted.
    const bool realtime = ctx.mode() == Mode::realtime;
    uint64_t skipped = 0;
    auto on_states = [&] {
      msg::PlantState s;
      std::optional<msg::PlantState> newest;
      while (!retired && take_state(states, steps, ctx, s)) {
        if (!realtime) {
          on_state(s);
          continue;
        }
        if (newest) ++skipped;
        newest = s;
      }
      if (newest && !retired) on_state(*newest);
      if (role == Role::joining && !join_deadline && !held.empty()) {
        ask_handover(held.front().step());
        wake.set_trigger_value(true);
      }
      if (retired) wake.set_trigger_value(true);
    };
    auto hot = states.on_data(lock, on_states);  // before READY (a joiner's first states wait for the next one)
    ctx.ready("controller " + controller_id + " strength " + std::to_string(strength) + ", local control readers " +
              std::to_string(out.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(wake);
    w.attach(events.condition());
    w.attach(admin_in.condition());
    w.attach(replies_in.condition());
    w.attach(hot.failed());
    // Lockstep: the whole loop pauses while a step waits (a failover waits out the dead owner's
    // 2 s lease), and the live controllers write nothing meanwhile; their liveliness, asserted
    // only by writes, ran out with the dead one's (CI, 2026-12-15: every local-control writer
    // "lost" at once after a kill). An idle worker therefore asserts it every lease/4. Under
    // `lock`, which the handler holds while it computes: a handler hung mid-step stops it, so a
    // hung controller still loses its region. Realtime needs none: states come every period.
    const auto keepalive = std::chrono::duration_cast<Clock::duration>(tdds::qos::local_control_lease(ctx.mode(), ctx.period()) / 4);
    while (!sig.requested()) {
      std::optional<Clock::time_point> until;
      {
        std::lock_guard g(lock);
        if (done || retired) break;
        if (role == Role::joining && join_deadline) until = join_deadline;
      }
      const Clock::duration idle = realtime ? Clock::duration(std::chrono::seconds(1)) : keepalive;
      if (until)
        w.wait(std::clamp<Clock::duration>(*until - Clock::now(), Clock::duration::zero(), idle));
      else
        w.wait(idle);
      wake.set_trigger_value(false);
      hot.rethrow_if_failed();
      std::lock_guard g(lock);
      if (!realtime) out.assert_liveliness();

      // Grants first: the states held meanwhile are then answered (or not) by the new role.
      msg::AdminReply rp;
      while (replies_in.take(rp)) {
        if (rp.kind() != msg::AdminKind::ADMIN_GRANT || rp.peer() != controller_id || role != Role::joining) continue;
        become_active(rp.step(), "granted by " + rp.controller_id().to_string());
      }
      if (role == Role::joining && join_deadline && Clock::now() >= *join_deadline) {
        const uint32_t from = held.empty() ? (steps.last() ? *steps.last() + 1 : 0) : held.back().step();
        ctx.log().warn("region {}: no grant within {} s (no live owner?): taking over alone from step {}", region,
                       takeover_timeout_s, from);
        become_active(from, "no grant");
      }

      msg::RunEvent e;
      while (events.take(e)) {
        // Only the plant's and the blender's own participants speak for them (admission.hpp).
        if (!part->announced_as(events.last_writer(), e.source().to_string())) continue;
        if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && o.exit_on_stop) done = true;
        if (e.kind() == msg::RunEventKind::EVENT_CONTROLLER_CHANGE && e.source() == "blender" && e.region() == region)
          owner = e.to_controller().to_string();
      }

      msg::AdminRequest rq;
      while (admin_in.take(rq)) {
        if (!handled.insert(rq.request_id().to_string()).second) continue;
        if (rq.region() != 0 && rq.region() != region) continue;
        if (rq.target().size() != 0 && rq.target() != controller_id) continue;
        if (rq.sender() == controller_id) continue;
        switch (rq.kind()) {
          case msg::AdminKind::ADMIN_STATUS:
            reply(msg::AdminKind::ADMIN_STATUS, rq.request_id().to_string());
            break;
          case msg::AdminKind::ADMIN_HANDOVER: {
            // Only the region's owner grants (a standby never does); before the run nobody
            // answered and the first worker asked grants from step 0.
            const bool is_owner = owner == controller_id || (owner.empty() && !last_answered);
            if (role != Role::active || !is_owner || rq.strength() <= strength) {
              ctx.log().info("handover request from {} (strength {}) ignored: {} {} strength {}", rq.sender().to_string(),
                             rq.strength(), role_name(), controller_id, strength);
              break;
            }
            // One more step of margin (realtime); never before the first state the joiner holds.
            retire_at = std::max<uint32_t>(last_answered ? *last_answered + 2 : 0, rq.step());
            successor = rq.sender().to_string();
            role = Role::retiring;
            ctx.log().info("region {}: handing over to {} from step {} (last answered {})", region, successor,
                           *retire_at, last_answered ? std::to_string(*last_answered) : std::string("none"));
            reply(msg::AdminKind::ADMIN_GRANT, rq.request_id().to_string());
            if (steps.last() && *steps.last() >= *retire_at) retired = true;
            break;
          }
          case msg::AdminKind::ADMIN_RETIRE:
            if (rq.target() != controller_id) break;  // never retire on a broadcast
            ctx.log().info("retire requested by {}", rq.sender().to_string());
            retire_at = last_answered ? *last_answered + 1 : 0;
            role = Role::retiring;
            retired = true;
            break;
          case msg::AdminKind::ADMIN_RESEND:
            if (owner == controller_id) break;  // the owner's sample was delivered already
            for (const auto& a : answers)
              if (a.step() == rq.step()) {
                checked(out.write(a), "local_control (resend)", a.step());
                ++resent;
                ctx.log().info("region {}: step {} written again (blender's request {})", region, rq.step(),
                               rq.request_id().to_string());
              }
            break;
          default:
            break;
        }
      }
    }
    hot.stop();  // from here on this thread alone
    if (retired) {
      out.wait_acked(std::chrono::milliseconds(1000));
      role = Role::retiring;
      reply(msg::AdminKind::ADMIN_RETIRED, "");
      ctx.log().info("region {}: retired after step {}{}", region,
                     last_answered ? std::to_string(*last_answered) : std::string("none"),
                     successor.empty() ? std::string() : ", successor " + successor);
      admin_out.wait_acked(std::chrono::milliseconds(1000));
    }
    ctx.log().info("stopping: {} local controls published ({} not solved, {} written again), {} stale states "
                   "skipped (realtime), {} refused, {} write failures, {} foreign samples ({} intrusions)",
                   published, failed, resent, skipped, ctx.refused(), write_failures, states.foreign(),
                   ctx.intrusions());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-mpc-worker: error: %s\n", e.what());
    return 1;
  }
}
