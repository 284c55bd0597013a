// tsmpc-blender: for step k, the memberships mu(k) and the four local controls u_j(k) ->
// u(k) with the core's blend() (common/control/blend.hpp). Lockstep: waits for everything.
// Realtime: waits until a deadline within the period, then blends over the regions that answered
// (renormalised, degraded) or holds (du = 0) if none did. Realtime never gets stuck on a step
// whose state never came: such a step is dropped when a newer state exists, when its first sample
// is kStalePeriods periods old, or when a sample of a step beyond the window arrives (the window
// then moves so that the newest step is inside it; every step passed over is dropped). Dropped
// steps are counted and recorded (late_sample events). Lockstep never drops a step.
//
// Controllers (docs/operations.md): per region and step exactly one local control is used. The
// LocalControl reader is EXCLUSIVE (only the strongest live writer's samples are delivered); if two
// controllers' samples of one step still arrive (ownership changing between them), the stronger
// one is kept and the other counted as superseded. Whenever the controller used for a region
// changes, a controller_change event is published at that step ("region=N from=A to=B
// strength=S"). Lockstep: when a LocalControl writer is lost (dead owner) while a step waits for
// its region, the region's other workers are asked to write that step again (AdminRequest RESEND).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <mutex>
#include <optional>
#include <set>

#include "service_util.hpp"

#include "control/blend.hpp"

namespace tdds = tsmpc::dds;
namespace control = tsmpc::control;
namespace qp = tsmpc::qp;
using namespace tsmpc::svc;
namespace fdds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

struct Pending {
  std::optional<msg::PlantState> state;
  std::optional<msg::Membership> mem;
  std::array<std::optional<msg::LocalControl>, tdds::kRegions> local;
  std::optional<Clock::time_point> deadline;
  std::optional<Clock::time_point> stale_at;  // realtime: drop the step if its state is not here by then
  uint8_t mask() const {
    uint8_t m = 0;
    for (int j = 0; j < tdds::kRegions; ++j)
      if (local[static_cast<std::size_t>(j)]) m |= static_cast<uint8_t>(1u << j);
    return m;
  }
  bool complete() const { return state && mem && mask() == control::kAllRegions; }
};

constexpr uint32_t kWindow = 64;  // steps ahead of the last closed one we accept (buffered)
// Realtime: a step whose plant state has not arrived this many periods after its first sample
// (local control or memberships) is dropped: the state was lost (KEEP_LAST) or is hopelessly late.
constexpr int kStalePeriods = 4;

}  // namespace

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-blender: blends the local controls with the memberships into the command u(k)"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string system_path;
  double deadline_fraction = 0.6;
  int expect_readers = 2, expect_workers = 4;
  app.add_option("--system", system_path, "System configuration (YAML)")->required()->check(CLI::ExistingFile);
  app.add_option("--deadline", deadline_fraction,
                 "Realtime: blend at this fraction of the period after state k arrived")
      ->check(CLI::Range(0.05, 0.95))
      ->capture_default_str();
  app.add_option("--expect-readers", expect_readers, "Command readers to wait for (plant, recorder)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_option("--expect-workers", expect_workers, "LocalControl writers to wait for at start-up")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  tdds::parse_or_exit(app, argc, argv);

  try {
    const control::SystemConfig cfg = load_system(system_path);
    tdds::ServiceContext ctx("blender", o, sig);
    if (ctx.period().count() == 0) ctx.set_period(seconds(cfg.scenario.Ts));
    const bool realtime = ctx.mode() == Mode::realtime;
    const auto budget = std::chrono::duration_cast<Clock::duration>(ctx.period() * deadline_fraction);
    auto part = ctx.participant();
    tdds::Reader<msg::PlantState> states(part, tdds::qos::plant_state_reader(ctx.mode(), ctx.period()));
    tdds::Reader<msg::Membership> mems(part, tdds::qos::membership_reader(ctx.mode(), ctx.period()));
    tdds::Reader<msg::LocalControl> locals(part, tdds::qos::local_control_reader(ctx.mode(), ctx.period()));
    tdds::Writer<msg::Command> out(part, tdds::qos::command_writer(ctx.mode(), ctx.period()));
    EventWatcher events(part);
    tdds::Reader<msg::AdminRequest> admin_in(part, tdds::qos::run_event_reader());
    tdds::Reader<msg::AdminReply> replies_in(part, tdds::qos::run_event_reader());
    tdds::Writer<msg::AdminReply> admin_out(part, tdds::qos::run_event_writer());
    tdds::Writer<msg::AdminRequest> requests_out(part, tdds::qos::run_event_writer());

    ctx.log().info("domain {}, mode {}{}", o.domain, tdds::to_string(ctx.mode()),
                   realtime ? fmt::format(", period {} ms, deadline {} ms", ctx.period().count() / 1e6,
                                          std::chrono::duration<double, std::milli>(budget).count())
                            : std::string());
    const auto sm = fdds::StatusMask::subscription_matched();
    if (!ctx.wait_until(
            [&] {
              return states.matched() >= 1 && mems.matched() >= 1 && locals.matched() >= expect_workers &&
                     out.matched_in_deployment() >= expect_readers;
            },
            {&states.condition(sm), &mems.condition(sm), &locals.condition(sm), &out.condition(matched_mask())},
            seconds(o.startup_timeout_s))) {
      if (sig.requested()) return 0;
      ctx.log().error("start-up timeout: plant {}, estimator {}, workers {}/{}, command readers {}/{}",
                      states.matched(), mems.matched(), locals.matched(), expect_workers, out.matched_in_deployment(),
                      expect_readers);
      return 3;
    }
    for (auto* c : {&states.condition(), &mems.condition()}) c->set_enabled_statuses(fdds::StatusMask::data_available());
    // LocalControl: also wake when a writer is lost (liveliness or match), to ask for a resend.
    locals.condition().set_enabled_statuses(fdds::StatusMask::data_available() << fdds::StatusMask::liveliness_changed()
                                            << fdds::StatusMask::subscription_matched());

    // Per region: the controller used at the last blended step (empty before step 0).
    struct Used {
      std::string id, previous;
      int32_t strength = 0;
      uint32_t since = 0;
    };
    std::array<Used, tdds::kRegions> used{};
    std::set<std::string> retiring;  // controllers that handed over (their loss is no failure)
    std::optional<Clock::time_point> resend_at;
    int resend_rounds = 0;
    uint64_t superseded = 0, resend_requests = 0, admin_seq = 0;

    std::map<uint32_t, Pending> pending;
    std::optional<uint32_t> last_done;  // last blended step
    std::optional<uint32_t> closed;     // last closed step: blended, or (realtime) dropped
    uint64_t published = 0, degraded = 0, held = 0, late = 0, misses = 0, dropped = 0, resyncs = 0;
    uint64_t write_failures = 0, drops = 0;
    const auto stale_after = std::chrono::duration_cast<Clock::duration>(ctx.period() * kStalePeriods);
    // Every write() is checked: logged (rate-limited), counted, a fault event; never thrown.
    auto checked = [&](bool ok, const char* what, uint32_t step) {
      if (ok) return true;
      ++write_failures;
      if (write_failures <= 20 || write_failures % 1000 == 0)
        ctx.log().error("step {}: {} write() failed [{} failures]", step, what, write_failures);
      ctx.event(msg::RunEventKind::EVENT_FAULT, step, std::string(what) + " write() failed");
      return false;
    };
    // Realtime: close every open step below `base` without a command (counted, one event).
    auto drop_below = [&](uint32_t base, const std::string& why) {
      const uint32_t from = closed ? *closed + 1 : (pending.empty() ? base : std::min(base, pending.begin()->first));
      if (base <= from) return;
      const uint64_t n = base - from;
      dropped += n;
      ++drops;
      pending.erase(pending.begin(), pending.lower_bound(base));
      closed = base - 1;
      if (drops <= 20 || drops % 1000 == 0)
        ctx.log().warn("steps {}..{} dropped without a command: {} [{} dropped]", from, base - 1, why, dropped);
      ctx.event(msg::RunEventKind::EVENT_LATE_SAMPLE, from,
                "steps " + std::to_string(from) + ".." + std::to_string(base - 1) + " dropped: " + why);
    };
    StepTracker state_steps(ctx.mode());

    // A sample for `step`: refused if it is stale (lockstep) or too far ahead; late in realtime.
    // Realtime: a step beyond the window moves the window (the blender follows the newest step).
    auto admit = [&](const char* topic, uint32_t step) -> bool {
      if (closed && step <= *closed) {
        if (realtime) {
          ++late;
          if (late <= 20 || late % 1000 == 0)
            ctx.log().warn("late {} sample for step {} (step {} already closed) [{} late]", topic, step, *closed, late);
          ctx.event(msg::RunEventKind::EVENT_LATE_SAMPLE, step, std::string(topic) + " arrived after the blend");
        } else {
          ctx.refuse(topic, step, "step already blended (last " + std::to_string(*closed) + ")");
        }
        return false;
      }
      const uint32_t base = closed ? *closed + 1 : 0;
      if (closed && step >= base + kWindow) {
        if (!realtime) {
          ctx.refuse(topic, step, "step too far ahead of " + std::to_string(base));
          return false;
        }
        ++resyncs;
        drop_below(step - kWindow + 1, std::string(topic) + " of step " + std::to_string(step) +
                                           " is beyond the window of " + std::to_string(kWindow) + " steps");
      }
      return true;
    };
    // A new open step (realtime): when to give up on its state.
    auto open_step = [&](uint32_t step) -> Pending& {
      auto& p = pending[step];
      if (realtime && !p.stale_at) p.stale_at = Clock::now() + budget + stale_after;
      return p;
    };

    auto publish = [&](uint32_t step, Pending& p) {
      const msg::PlantState& s = *p.state;
      const control::Vec3 u_prev = to_vec<3>(s.u_prev());
      std::array<control::Vec3, control::kRegions> u_local;
      for (int j = 0; j < control::kRegions; ++j) {
        const auto& l = p.local[static_cast<std::size_t>(j)];
        u_local[static_cast<std::size_t>(j)] = l ? to_vec<3>(l->u()) : u_prev;
      }
      for (int j = 0; j < control::kRegions; ++j) {
        const auto& l = p.local[static_cast<std::size_t>(j)];
        auto& u = used[static_cast<std::size_t>(j)];
        if (!l || l->controller_id() == u.id) continue;
        u.previous = u.id.empty() ? "-" : u.id;
        u.id = l->controller_id().to_string();
        u.strength = l->strength();
        u.since = step;
        ctx.log().info("step {}: region {} controller {} -> {} (strength {})", step, j + 1, u.previous, u.id, u.strength);
        msg::RunEvent e;
        e.kind(msg::RunEventKind::EVENT_CONTROLLER_CHANGE);
        e.step(step);
        e.region(static_cast<uint8_t>(j + 1));
        e.from_controller(u.previous);
        e.to_controller(u.id);
        e.strength(u.strength);
        e.text("region " + std::to_string(j + 1) + ": " + u.previous + " -> " + u.id + " (strength " +
               std::to_string(u.strength) + ")");
        ctx.event(std::move(e));
      }
      msg::Command c;
      c.run_id(s.run_id());
      c.step(step);
      if (p.mem) {
        const control::BlendResult b = control::blend(p.mem->mu(), u_local, p.mask(), u_prev);
        c.u(to_arr<3>(b.u));
        c.regions_mask(b.regions_mask);
        c.degraded(b.degraded);
        if (b.held) ++held;
      } else {  // no memberships: nothing to weigh with, hold u(k-1)
        c.u(s.u_prev());
        c.regions_mask(0);
        c.degraded(true);
        ++held;
      }
      checked(out.write(c), "command", step);
      ++published;
      if (c.degraded()) {
        ++degraded;
        std::string missing;
        if (!p.mem) missing += " memberships";
        for (int j = 0; j < control::kRegions; ++j)
          if (!p.local[static_cast<std::size_t>(j)]) missing += " region" + std::to_string(j + 1);
        ++misses;
        if (degraded <= 20 || degraded % 1000 == 0)
          ctx.log().warn("step {}: degraded command, missing:{} [{} degraded]", step, missing, degraded);
        ctx.event(msg::RunEventKind::EVENT_DEADLINE_MISS, step, "blend deadline: missing" + missing);
      }
      last_done = step;
      closed = step;
      pending.erase(pending.begin(), pending.upper_bound(step));
    };

    // Lockstep: every loop sample is handled on the receive thread (tdds::DataCallback: one
    // wake-up per delivery) and the step blended there; this thread handles the control plane
    // (lost writers and resends, admin requests, events). Realtime: this thread does it all, as
    // it must wake at the deadlines anyway. Both run under `lock`.
    std::mutex lock;
    auto take_states = [&] {
        msg::PlantState s;
        while (take_state(states, state_steps, ctx, s)) {
          if (!admit(tdds::topic::plant_state, s.step())) continue;
          if (!ctx.has_run_id()) ctx.set_run_id(s.run_id().to_string());
          auto& p = open_step(s.step());
          p.state = s;
          if (realtime) p.deadline = Clock::now() + budget;
        }
    };
    auto take_mems = [&] {
        msg::Membership m;
        while (mems.take(m)) {
          if (auto bad = tdds::invalid(m)) { ctx.refuse(tdds::topic::membership, m.step(), *bad); continue; }
          if (!admit(tdds::topic::membership, m.step())) continue;
          mems.bind_to_last_writer();  // the estimator of the first valid membership is the run's
          auto& p = open_step(m.step());
          if (p.mem) { ctx.refuse(tdds::topic::membership, m.step(), "duplicate memberships"); continue; }
          p.mem = m;
        }
    };
    auto take_locals = [&] {
        msg::LocalControl l;
        while (locals.take(l)) {
          if (auto bad = tdds::invalid(l)) { ctx.refuse(tdds::topic::local_control, l.step(), *bad); continue; }
          if (!admit(tdds::topic::local_control, l.step())) continue;
          auto& slot = open_step(l.step()).local[static_cast<std::size_t>(l.region() - 1)];
          if (slot) {
            // Two answers of one step: ownership changed between them, or a standby wrote its
            // answer again. Exactly one is used: the stronger one (the first on a tie).
            ++superseded;
            if (l.strength() > slot->strength()) {
              ctx.log().info("step {} region {}: {} (strength {}) supersedes {}", l.step(), int(l.region()),
                             l.controller_id().to_string(), l.strength(), slot->controller_id().to_string());
              slot = l;
            }
            continue;
          }
          slot = l;
        }
    };
    auto blend_ready = [&] {
        // Blend in step order: complete steps at once; in realtime also expired deadlines, and an
        // older step is closed as soon as a newer state exists.
        for (;;) {
          if (pending.empty()) break;
          auto it = pending.begin();
          Pending& p = it->second;
          if (!p.state) {  // state k not yet here: never blend without u(k-1)
            bool later_state = false;
            for (auto j = std::next(it); j != pending.end(); ++j) later_state = later_state || j->second.state.has_value();
            const bool stale = realtime && p.stale_at && Clock::now() >= *p.stale_at;
            if (realtime && (later_state || stale)) {  // state k never seen (KEEP_LAST) or far too late
              drop_below(it->first + 1, later_state ? "plant state never received, a newer state exists"
                                                    : "plant state not received within " +
                                                          std::to_string(kStalePeriods) + " periods");
              continue;
            }
            break;
          }
          const bool expired = realtime && p.deadline && Clock::now() >= *p.deadline;
          const bool superseded = realtime && std::next(it) != pending.end() && std::next(it)->second.state;
          if (p.complete() || expired || superseded)
            publish(it->first, p);
          else
            break;
        }
    };
    std::vector<tdds::DataCallbackGuard> hot;
    if (!realtime) {  // before READY: no loop sample is written before every service is ready
      hot.push_back(states.on_data(lock, [&] { take_states(); blend_ready(); }));
      hot.push_back(mems.on_data(lock, [&] { take_mems(); blend_ready(); }));
      hot.push_back(locals.on_data(lock, [&] { take_locals(); blend_ready(); }));
    }
    ctx.ready("workers " + std::to_string(locals.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(states.condition());
    w.attach(mems.condition());
    w.attach(locals.condition());
    w.attach(events.condition());
    w.attach(admin_in.condition());
    w.attach(replies_in.condition());
    for (auto& h : hot) w.attach(h.failed());
    while (!sig.requested()) {
      // Realtime: wake at the earliest open deadline.
      std::optional<Clock::time_point> next;
      {
        std::lock_guard g(lock);
        for (auto& [k, p] : pending)
          if (p.deadline && (!next || *p.deadline < *next)) next = p.deadline;
        if (!pending.empty()) {  // only the oldest open step is ever dropped as stale
          const Pending& h = pending.begin()->second;
          if (!h.state && h.stale_at && (!next || *h.stale_at < *next)) next = h.stale_at;
        }
        if (resend_at && (!next || *resend_at < *next)) next = resend_at;
      }
      if (next)
        w.wait(*next - Clock::now());
      else
        w.wait_forever();
      for (auto& h : hot) h.rethrow_if_failed();

      // A LocalControl writer lost (killed owner, or a worker that exited): lockstep re-asks.
      // Read before taking `lock`: the reader's status takes the reader's own mutex.
      const fdds::StatusMask changes = locals.get()->get_status_changes();
      fdds::LivelinessChangedStatus lv;
      fdds::SubscriptionMatchedStatus ms;
      const bool status_changed = changes.is_active(fdds::StatusMask::liveliness_changed()) ||
                                  changes.is_active(fdds::StatusMask::subscription_matched());
      if (status_changed) {
        locals.get()->get_liveliness_changed_status(lv);
        locals.get()->get_subscription_matched_status(ms);
      }
      std::lock_guard g(lock);
      if (status_changed &&
          (lv.not_alive_count_change > 0 || lv.alive_count_change < 0 || ms.current_count_change < 0)) {
        ctx.log().info("a local-control writer was lost (alive {}, matched {})", lv.alive_count, ms.current_count);
        if (!realtime) {
          // 200 ms: every reader of the topic (the recorder too) releases the dead owner's
          // instance within this margin, so the standby's repeated sample reaches them all
          // (20 ms was too short once under CI load: the recorder, later than the blender to
          // notice the loss, dropped the repeated sample and missed one local control).
          resend_at = Clock::now() + std::chrono::milliseconds(200);
          resend_rounds = 0;
        }
      }
      if (realtime) {
        take_states();
        take_mems();
        take_locals();
        blend_ready();
      }

      // Lockstep resend: the oldest open step still lacks a region whose controller was lost.
      if (resend_at && Clock::now() >= *resend_at) {
        resend_at.reset();
        auto it = pending.begin();
        if (it != pending.end() && it->second.state) {
          int asked = 0;
          for (int j = 0; j < control::kRegions; ++j) {
            if (it->second.local[static_cast<std::size_t>(j)]) continue;
            if (retiring.count(used[static_cast<std::size_t>(j)].id)) continue;  // its successor answers
            msg::AdminRequest rq;
            rq.request_id("blender-" + std::to_string(::getpid()) + "-" + std::to_string(++admin_seq));
            rq.kind(msg::AdminKind::ADMIN_RESEND);
            rq.region(static_cast<uint8_t>(j + 1));
            rq.sender("blender");
            rq.step(it->first);
            checked(requests_out.write(rq), "admin resend request", it->first);
            ++asked;
            ++resend_requests;
            ctx.log().warn("step {}: region {} lost its controller {}; asking its standby to answer again", it->first,
                           j + 1, used[static_cast<std::size_t>(j)].id);
          }
          if (asked && ++resend_rounds < 50) resend_at = Clock::now() + std::chrono::milliseconds(200);
        }
      }

      msg::AdminReply rp;
      while (replies_in.take(rp))
        if (rp.kind() == msg::AdminKind::ADMIN_GRANT || rp.kind() == msg::AdminKind::ADMIN_RETIRED)
          retiring.insert(rp.controller_id().to_string());
      msg::AdminRequest rq;
      while (admin_in.take(rq)) {
        if (rq.kind() != msg::AdminKind::ADMIN_STATUS) continue;
        for (int j = 0; j < control::kRegions; ++j) {
          if (rq.region() != 0 && rq.region() != j + 1) continue;
          const auto& u = used[static_cast<std::size_t>(j)];
          msg::AdminReply r;
          r.request_id(rq.request_id());
          r.kind(msg::AdminKind::ADMIN_OWNER);
          r.region(static_cast<uint8_t>(j + 1));
          r.controller_id(u.id);
          r.source("blender");
          r.role("blender");
          r.strength(u.strength);
          r.answered(last_done.has_value());
          r.last_step(last_done.value_or(0));
          r.step(u.since);
          r.peer(u.previous);
          checked(admin_out.write(r), "admin owner reply", last_done.value_or(0));
        }
      }
      if (events.poll() && o.exit_on_stop) break;
    }
    hot.clear();  // from here on this thread alone
    ctx.log().info("stopping: {} commands ({} degraded, {} held), {} late samples, {} steps dropped ({} window "
                   "moves), {} refused, {} reader deadline misses, {} superseded local controls, {} resend requests, "
                   "{} write failures, {} foreign samples ({} intrusions)",
                   published, degraded, held, late, dropped, resyncs, ctx.refused(),
                   locals.requested_deadline_missed_total(), superseded, resend_requests, write_failures,
                   states.foreign() + mems.foreign() + locals.foreign(), ctx.intrusions());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-blender: error: %s\n", e.what());
    return 1;
  }
}
