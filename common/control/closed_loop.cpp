#include "control/closed_loop.hpp"

#include <iomanip>
#include <ostream>

namespace tsmpc::control {

Controllers make_controllers(const SystemConfig& cfg, const TuningSet& tuning) {
  if (tuning.regions.size() != static_cast<std::size_t>(cfg.model->nv()))
    throw std::invalid_argument("controllers: a tuning of " + std::to_string(tuning.regions.size()) +
                                " regions for model '" + cfg.model->name() + "' of " + std::to_string(cfg.model->nv()) +
                                " vertices");
  Controllers c;
  for (const auto& t : tuning.regions) {
    c.push_back(std::make_unique<LocalMpc>(make_local_problem(cfg, t), cfg.qp));
    c.back()->activate();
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

  const std::size_t nv = controllers.size();
  ClosedLoopResult res;
  res.steps.reserve(n);
  InputVec u_prev = sc.u_prev0;
  std::vector<InputVec> u_local(nv);
  std::vector<LocalControl> local(nv);
  for (int k = 0; k < n; ++k) {
    for (const auto& ch : opt.changes)
      if (ch.step == k) {
        controllers[ch.tuning.region - 1] = std::make_unique<LocalMpc>(make_local_problem(cfg, ch.tuning), cfg.qp);
        controllers[ch.tuning.region - 1]->activate();
      }
    const PlantSample& ps = plant.sample();
    const MpcInput in{ps.x_meas, plant.previous_measurement(), u_prev, sc.reference_at(k)};
    const Memberships mem = memberships(in.x);
    StepRecord& r = res.steps.emplace_back();
    r.status.resize(nv);
    for (std::size_t j = 0; j < nv; ++j) {
      r.status[j] = controllers[j]->update(in, local[j]);
      u_local[j] = local[j].u;
    }
    const BlendResult b = blend(mem.mu, u_local, all_regions(static_cast<int>(nv)), u_prev);
    r.step = k;
    r.t = k * sc.Ts;
    r.x = in.x;
    r.x_prev = in.x_prev;
    r.x_true = ps.x_true;
    r.disturbance = ps.disturbance;
    r.torque = ps.torque;
    r.u_prev = u_prev;
    r.y_des = in.y_des;
    r.mem = {mem.theta, mem.mu, mem.clamped};
    r.local.reserve(nv);
    for (const auto& l : local)
      r.local.push_back({l.u, l.du, l.qp_status, l.iterations, l.solve_us, l.objective, l.slack});
    r.blend = {b.u, b.du, b.weights, b.regions_mask, b.degraded, b.held};
    plant.advance(b.u);
    u_prev = b.u;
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
  const auto row = [&out](const auto& v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) out << ',' << v[i];
  };
  for (const auto& s : r.steps) {
    out << s.step << ',' << s.t;
    row(s.x);
    row(s.blend.u);
    row(s.mem.mu);
    row(s.y_des);
    row(s.mem.theta);
    out << ',' << int(s.mem.outside()) << ',' << int(s.blend.degraded);
    for (const auto& l : s.local) {
      row(l.u);
      out << ',' << qp::to_string(l.qp_status) << ',' << l.iterations << ',' << l.solve_us;
    }
    row(s.x_true);
    row(s.disturbance);
    row(s.torque);
    out << '\n';
  }
}

}  // namespace tsmpc::control
