#include "control/closed_loop.hpp"

#include <iomanip>
#include <ostream>

namespace tsmpc::control {

Controllers make_controllers(const SystemConfig& cfg, const TuningSet& tuning) {
  Controllers c;
  for (int j = 0; j < kRegions; ++j) {
    c[j] = std::make_unique<LocalMpc>(make_local_problem(cfg, tuning.regions[j]), cfg.qp);
    c[j]->activate();
  }
  return c;
}

ClosedLoopResult run_closed_loop(const SystemConfig& cfg, const TuningSet& tuning, const ClosedLoopOptions& opt) {
  auto controllers = make_controllers(cfg, tuning);
  return run_closed_loop(cfg, controllers, opt);
}

ClosedLoopResult run_closed_loop(const SystemConfig& cfg, Controllers& controllers, const ClosedLoopOptions& opt) {
  for (auto& c : controllers) c->activate();
  const auto& sc = cfg.scenario;
  SimulatedPlant plant(*cfg.model, cfg.plant, cfg.integrator, sc.Ts, sc.x0, sc.u_prev0);
  const MembershipMap memberships(*cfg.model);
  const int n = opt.steps > 0 ? opt.steps : sc.steps;

  ClosedLoopResult res;
  res.steps.reserve(n);
  Vec3 u_prev = sc.u_prev0;
  for (int k = 0; k < n; ++k) {
    for (const auto& ch : opt.changes)
      if (ch.step == k) {
        controllers[ch.tuning.region - 1] = std::make_unique<LocalMpc>(make_local_problem(cfg, ch.tuning), cfg.qp);
        controllers[ch.tuning.region - 1]->activate();
      }
    const PlantSample& ps = plant.sample();
    StepRecord r;
    r.step = k;
    r.t = k * sc.Ts;
    r.x = ps.x_meas;
    r.x_prev = plant.previous_measurement();
    r.x_true = ps.x_true;
    r.disturbance = ps.disturbance;
    r.torque = ps.torque;
    r.u_prev = u_prev;
    r.y_des = sc.reference_at(k);
    r.mem = memberships(r.x);
    const MpcInput in{r.x, r.x_prev, u_prev, r.y_des};
    std::array<Vec3, kRegions> u_local;
    for (int j = 0; j < kRegions; ++j) {
      r.status[j] = controllers[j]->update(in, r.local[j]);
      u_local[j] = r.local[j].u;
    }
    r.blend = blend(r.mem.mu, u_local, kAllRegions, u_prev);
    plant.advance(r.blend.u);
    u_prev = r.blend.u;
    res.steps.push_back(r);
  }
  res.final_state = plant.sample().x_true;
  res.integrator_steps = plant.integrator_steps();
  return res;
}

void write_csv(std::ostream& out, const ClosedLoopResult& r, const model::Model& m) {
  out << "step,t";
  for (const auto& s : m.states()) out << ',' << s.name;
  for (int i = 1; i <= m.nu(); ++i) out << ",u" << i;
  for (int j = 1; j <= m.nv(); ++j) out << ",mu" << j;
  for (int i = 1; i <= m.ny(); ++i) out << ",ydes" << i;
  for (const auto& z : m.premises()) out << ',' << z.name;
  out << ",outside,degraded";
  for (int j = 1; j <= m.nv(); ++j) {
    for (int i = 1; i <= m.nu(); ++i) out << ",oa" << j << "_u" << i;
    out << ",oa" << j << "_status,oa" << j << "_iter,oa" << j << "_solve_us";
  }
  for (const auto& s : m.states()) out << ',' << s.name << "_true";
  for (int i = 1; i <= m.nu(); ++i) out << ",d" << i;
  for (int i = 1; i <= m.nu(); ++i) out << ",torque" << i;
  out << '\n' << std::setprecision(17);
  for (const auto& s : r.steps) {
    out << s.step << ',' << s.t;
    for (int i = 0; i < kNx; ++i) out << ',' << s.x[i];
    for (int i = 0; i < kNu; ++i) out << ',' << s.blend.u[i];
    for (int j = 0; j < kRegions; ++j) out << ',' << s.mem.mu[j];
    for (int i = 0; i < kNy; ++i) out << ',' << s.y_des[i];
    out << ',' << s.mem.theta[0] << ',' << s.mem.theta[1] << ',' << int(s.mem.outside()) << ','
        << int(s.blend.degraded);
    for (int j = 0; j < kRegions; ++j) {
      for (int i = 0; i < kNu; ++i) out << ',' << s.local[j].u[i];
      out << ',' << qp::to_string(s.local[j].qp_status) << ',' << s.local[j].iterations << ',' << s.local[j].solve_us;
    }
    for (int i = 0; i < kNx; ++i) out << ',' << s.x_true[i];
    for (int i = 0; i < kNu; ++i) out << ',' << s.disturbance[i];
    for (int i = 0; i < kNu; ++i) out << ',' << s.torque[i];
    out << '\n';
  }
}

}  // namespace tsmpc::control
