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

void write_csv(std::ostream& out, const ClosedLoopResult& r) {
  out << "step,t,phi,phi_dot,theta,theta_dot,psi,psi_dot,u1,u2,u3,mu1,mu2,mu3,mu4,ydes1,ydes2,ydes3,"
         "theta1,theta2,outside,degraded";
  for (int j = 1; j <= kRegions; ++j)
    out << ",oa" << j << "_u1,oa" << j << "_u2,oa" << j << "_u3,oa" << j << "_status,oa" << j << "_iter,oa" << j
        << "_solve_us";
  out << ",phi_true,phi_dot_true,theta_true,theta_dot_true,psi_true,psi_dot_true,d1,d2,d3,torque1,torque2,torque3";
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
