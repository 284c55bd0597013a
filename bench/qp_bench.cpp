// QP solve-time benchmark over the real QPs of the default scenario (4 regions x 100 steps; any
// system file's: one QP per vertex of its model and step):
// cold start, warm start (in run order, as the workers solve them) and the floor, a plain Eigen
// LDLT solve of the unconstrained problem with the same factored Hessian. Reports median, p99,
// max and iterations, and ratios against the floor measured in the same run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "control/closed_loop.hpp"

using namespace tsmpc::control;
using Clock = std::chrono::steady_clock;

namespace {
struct Problem {
  int region;
  Eigen::VectorXd g, lb, ub;
};
struct Stats {
  double median, p99, max;
};
Stats stats(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const auto rank = [&](double q) { return v[std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(q * v.size())) - 1)]; };
  return {v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]), rank(0.99), v.back()};
}
}  // namespace

int main(int argc, char** argv) {
  const std::string config = argc > 1 ? argv[1] : TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml";
  const int reps = argc > 2 ? std::atoi(argv[2]) : 50;
  const SystemConfig cfg = load_system_config(config);

  // Record every QP of the run in order.
  auto ctl = make_controllers(cfg, cfg.tuning);
  const int nv = cfg.model->nv();
  std::vector<Problem> qps;
  {
    CvodePlant plant(*cfg.model, cfg.integrator);
    const MembershipMap memberships(*cfg.model);
    StateVec x = cfg.scenario.x0, xp = x;
    InputVec up = cfg.scenario.u_prev0;
    std::vector<InputVec> ul(static_cast<std::size_t>(nv));
    for (int k = 0; k < cfg.scenario.steps; ++k) {
      const MpcInput in{x, xp, up, cfg.scenario.reference_at(k)};
      for (int j = 0; j < nv; ++j) {
        LocalControl out;
        ctl[j]->update(in, out);
        qps.push_back({j, ctl[j]->last_gradient(), ctl[j]->last_lower(), ctl[j]->last_upper()});
        ul[j] = out.u;
      }
      const BlendResult b = blend(memberships(x).mu, ul, all_regions(nv), up);
      xp = x;
      x = plant.advance(x, b.u, cfg.scenario.Ts);
      up = b.u;
    }
  }

  std::vector<std::unique_ptr<tsmpc::qp::DenseQpSolver>> warm, cold;
  std::vector<Eigen::LLT<Eigen::MatrixXd>> floor_llt;
  for (int j = 0; j < nv; ++j) {
    tsmpc::qp::QpSettings s = cfg.qp;
    s.warm_start = true;
    warm.push_back(std::make_unique<tsmpc::qp::DenseQpSolver>(ctl[j]->hessian(), ctl[j]->constraint_matrix(), s));
    s.warm_start = false;
    cold.push_back(std::make_unique<tsmpc::qp::DenseQpSolver>(ctl[j]->hessian(), ctl[j]->constraint_matrix(), s));
    floor_llt.emplace_back(ctl[j]->hessian());
  }
  const int n = static_cast<int>(ctl[0]->hessian().rows());
  Eigen::VectorXd z(n);

  std::vector<double> t_cold, t_warm, t_floor;
  std::vector<double> it_cold, it_warm;
  for (int r = 0; r < reps; ++r) {
    for (auto& w : warm) w->reset_warm_start();
    for (const auto& p : qps) {
      auto i1 = cold[p.region]->solve(p.g, p.lb, p.ub);
      auto i2 = warm[p.region]->solve(p.g, p.lb, p.ub);
      const auto t0 = Clock::now();
      z.noalias() = floor_llt[p.region].solve(-p.g);
      const auto t1 = Clock::now();
      t_cold.push_back(i1.solve_time_us);
      t_warm.push_back(i2.solve_time_us);
      t_floor.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      if (r == 0) {
        it_cold.push_back(i1.iterations);
        it_warm.push_back(i2.iterations + i2.warm_start_constraints);
        if ((cold[p.region]->x() - warm[p.region]->x()).cwiseAbs().maxCoeff() > 1e-8)
          std::fprintf(stderr, "warning: warm and cold solutions differ\n");
      }
    }
  }
  const Stats c = stats(t_cold), w = stats(t_warm), f = stats(t_floor), ic = stats(it_cold), iw = stats(it_warm);
  std::printf("QP benchmark: %zu QPs of '%s' (n = %d, m = %d) x %d repetitions\n", qps.size(), cfg.scenario.name.c_str(), n,
              static_cast<int>(ctl[0]->constraint_matrix().rows()), reps);
  std::printf("%-28s %10s %10s %10s %12s %12s\n", "solver", "median_us", "p99_us", "max_us", "median/floor", "iter(med/max)");
  std::printf("%-28s %10.2f %10.2f %10.2f %12.1f %8.0f/%.0f\n", "dual active set, cold", c.median, c.p99, c.max,
              c.median / f.median, ic.median, ic.max);
  std::printf("%-28s %10.2f %10.2f %10.2f %12.1f %8.0f/%.0f\n", "dual active set, warm", w.median, w.p99, w.max,
              w.median / f.median, iw.median, iw.max);
  std::printf("%-28s %10.2f %10.2f %10.2f %12.1f\n", "floor: Eigen LLT, no constr.", f.median, f.p99, f.max, 1.0);
  std::printf("(warm iterations count main-loop iterations plus re-added constraints)\n");
  return 0;
}
