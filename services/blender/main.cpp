// tsmpc-blender: for step k, the memberships mu(k) and the four local controls u_j(k) ->
// u(k) with the core's blend() (common/control/blend.hpp). Lockstep: waits for everything.
// Realtime: waits until a deadline within the period, then blends over the regions that answered
// (renormalised, degraded) or holds (du = 0) if none did.
#include <cstdio>
#include <map>
#include <optional>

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
  uint8_t mask() const {
    uint8_t m = 0;
    for (int j = 0; j < tdds::kRegions; ++j)
      if (local[static_cast<std::size_t>(j)]) m |= static_cast<uint8_t>(1u << j);
    return m;
  }
  bool complete() const { return state && mem && mask() == control::kAllRegions; }
};

constexpr uint32_t kWindow = 64;  // steps ahead of the last blended one we accept (buffered)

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

    ctx.log().info("domain {}, mode {}{}", o.domain, tdds::to_string(ctx.mode()),
                   realtime ? fmt::format(", period {} ms, deadline {} ms", ctx.period().count() / 1e6,
                                          std::chrono::duration<double, std::milli>(budget).count())
                            : std::string());
    const auto sm = fdds::StatusMask::subscription_matched();
    if (!ctx.wait_until(
            [&] {
              return states.matched() >= 1 && mems.matched() >= 1 && locals.matched() >= expect_workers &&
                     out.matched() >= expect_readers;
            },
            {&states.condition(sm), &mems.condition(sm), &locals.condition(sm), &out.condition(matched_mask())},
            seconds(o.startup_timeout_s))) {
      if (sig.requested()) return 0;
      ctx.log().error("start-up timeout: plant {}, estimator {}, workers {}/{}, command readers {}/{}",
                      states.matched(), mems.matched(), locals.matched(), expect_workers, out.matched(),
                      expect_readers);
      return 3;
    }
    for (auto* c : {&states.condition(), &mems.condition(), &locals.condition()})
      c->set_enabled_statuses(fdds::StatusMask::data_available());
    ctx.ready("workers " + std::to_string(locals.matched()));

    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(states.condition());
    w.attach(mems.condition());
    w.attach(locals.condition());
    w.attach(events.condition());

    std::map<uint32_t, Pending> pending;
    std::optional<uint32_t> last_done;
    uint64_t published = 0, degraded = 0, held = 0, late = 0, misses = 0;
    StepTracker state_steps(ctx.mode());

    // A sample for `step`: refused if it is stale (lockstep) or too far ahead; late in realtime.
    auto admit = [&](const char* topic, uint32_t step) -> bool {
      if (last_done && step <= *last_done) {
        if (realtime) {
          ++late;
          if (late <= 20 || late % 1000 == 0)
            ctx.log().warn("late {} sample for step {} (step {} already blended) [{} late]", topic, step, *last_done, late);
          ctx.event(msg::RunEventKind::EVENT_LATE_SAMPLE, step, std::string(topic) + " arrived after the blend");
        } else {
          ctx.refuse(topic, step, "step already blended (last " + std::to_string(*last_done) + ")");
        }
        return false;
      }
      const uint32_t base = last_done ? *last_done + 1 : 0;
      if (last_done && step >= base + kWindow) {
        ctx.refuse(topic, step, "step too far ahead of " + std::to_string(base));
        return false;
      }
      return true;
    };

    auto publish = [&](uint32_t step, Pending& p) {
      const msg::PlantState& s = *p.state;
      const control::Vec3 u_prev = to_vec<3>(s.u_prev());
      std::array<control::Vec3, control::kRegions> u_local;
      for (int j = 0; j < control::kRegions; ++j) {
        const auto& l = p.local[static_cast<std::size_t>(j)];
        u_local[static_cast<std::size_t>(j)] = l ? to_vec<3>(l->u()) : u_prev;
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
      out.write(c);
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
      pending.erase(pending.begin(), pending.upper_bound(step));
    };

    while (!sig.requested()) {
      // Realtime: wake at the earliest open deadline.
      std::optional<Clock::time_point> next;
      for (auto& [k, p] : pending)
        if (p.deadline && (!next || *p.deadline < *next)) next = p.deadline;
      if (next)
        w.wait(*next - Clock::now());
      else
        w.wait_forever();

      msg::PlantState s;
      while (states.take(s)) {
        if (auto bad = tdds::invalid(s)) { ctx.refuse(tdds::topic::plant_state, s.step(), *bad); continue; }
        if (auto bad = state_steps.accept(s.step())) { ctx.refuse(tdds::topic::plant_state, s.step(), *bad); continue; }
        if (!admit(tdds::topic::plant_state, s.step())) continue;
        if (ctx.run_id().empty()) ctx.set_run_id(s.run_id().to_string());
        auto& p = pending[s.step()];
        p.state = s;
        if (realtime) p.deadline = Clock::now() + budget;
      }
      msg::Membership m;
      while (mems.take(m)) {
        if (auto bad = tdds::invalid(m)) { ctx.refuse(tdds::topic::membership, m.step(), *bad); continue; }
        if (!admit(tdds::topic::membership, m.step())) continue;
        auto& p = pending[m.step()];
        if (p.mem) { ctx.refuse(tdds::topic::membership, m.step(), "duplicate memberships"); continue; }
        p.mem = m;
      }
      msg::LocalControl l;
      while (locals.take(l)) {
        if (auto bad = tdds::invalid(l)) { ctx.refuse(tdds::topic::local_control, l.step(), *bad); continue; }
        if (!admit(tdds::topic::local_control, l.step())) continue;
        auto& slot = pending[l.step()].local[static_cast<std::size_t>(l.region() - 1)];
        if (slot) { ctx.refuse(tdds::topic::local_control, l.step(), "duplicate for region " + std::to_string(l.region())); continue; }
        slot = l;
      }

      // Blend in step order: complete steps at once; in realtime also expired deadlines, and an
      // older step is closed as soon as a newer state exists.
      for (;;) {
        if (pending.empty()) break;
        auto it = pending.begin();
        Pending& p = it->second;
        if (!p.state) {  // state k not yet here: never blend without u(k-1)
          bool later_state = false;
          for (auto j = std::next(it); j != pending.end(); ++j) later_state = later_state || j->second.state.has_value();
          if (realtime && later_state) {  // state k was never seen (realtime KEEP_LAST): drop the step
            ++late;
            ctx.event(msg::RunEventKind::EVENT_LATE_SAMPLE, it->first, "plant state never received; step skipped");
            pending.erase(it);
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
      if (events.poll() && o.exit_on_stop) break;
    }
    ctx.log().info("stopping: {} commands ({} degraded, {} held), {} late samples, {} refused, {} reader deadline misses",
                   published, degraded, held, late, ctx.refused(),
                   locals.requested_deadline_missed_total());
    out.wait_acked(std::chrono::milliseconds(1000));
    ctx.flush();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-blender: error: %s\n", e.what());
    return 1;
  }
}
