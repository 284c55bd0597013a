// tuning_bench: the analytical tuner (all four regions) against the PSO baseline at its default
// budget, in the same run, on the default scenario. Prints the analytical tuner's median and p99
// over repetitions, the PSO wall time and simulation count, the ratio, and both tunings'
// closed-loop cost (the PSO's cost function) with the step indexes of each output.
//   tuning_bench [--config FILE] [--reps N] [--seed S] [--population P] [--iterations I]
//                [--analytical-threads T]   (1 = sequential, the default; 0 = all cores)
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "control/closed_loop.hpp"
#include "metrics/indexes.hpp"
#include "tuning/analytical.hpp"
#include "tuning/pso.hpp"

using namespace tsmpc;

namespace {

double max_rho(const control::SystemConfig& cfg, const control::TuningSet& t) {
  double m = 0.0;
  for (const auto& r : t.regions) {
    const auto a = tuning::region_model(cfg, r.region);
    m = std::max(m, control::unconstrained_gains(a, control::prediction_matrices(a, r.np, r.nc), r.lambda).spectral_radius);
  }
  return m;
}

void report(const char* name, const control::SystemConfig& cfg, const control::TuningSet& t) {
  const auto c = tuning::closed_loop_cost(cfg, t);
  const auto run = control::run_closed_loop(cfg, t);
  std::printf("%-11s cost %.6f (ITAE %.4f %.4f %.4f, CSE %.3e %.3e %.3e, QP failures %d)  max rho %.6f  SDI %.3f %%\n",
              name, c.total, c.itae[0], c.itae[1], c.itae[2], c.cse[0], c.cse[1], c.cse[2], c.qp_failures,
              max_rho(cfg, t), 100.0 * (1.0 - max_rho(cfg, t)));
  const int idx[3] = {0, 2, 4};
  for (int i = 0; i < 3; ++i) {
    std::vector<double> y, u;
    for (const auto& s : run.steps) {
      y.push_back(s.x[idx[i]]);
      u.push_back(s.blend.u[i]);
    }
    y.push_back(run.final_state[idx[i]]);
    const double r = cfg.scenario.references.front().y_des[i];
    const auto si = metrics::step_indexes(y, cfg.scenario.Ts, 0.0, r);
    const auto ci = metrics::control_indexes(u, cfg.scenario.Ts, cfg.scenario.u_prev0[i]);
    std::printf("            y%d: RT %.3f s  ST %s  OV %.3f %%  SE %.2e  CSE %.3e  CEE %.3e\n", i + 1, si.rise_time,
                si.settled ? (std::to_string(si.settling_time) + " s").c_str() : "not settled", si.overshoot_pct,
                si.static_error, ci.cse, ci.cee);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml";
  int reps = 200;
  tuning::PsoSettings ps;
  tuning::AnalyticalSettings as;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--config") config = argv[i + 1];
    else if (k == "--reps") reps = std::stoi(argv[i + 1]);
    else if (k == "--seed") ps.seed = std::stoull(argv[i + 1]);
    else if (k == "--population") ps.population = std::stoi(argv[i + 1]);
    else if (k == "--iterations") ps.iterations = std::stoi(argv[i + 1]);
    else if (k == "--analytical-threads") as.threads = std::stoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "tuning_bench: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  const auto cfg = control::load_system_config(config);

  // Analytical tuner: whole four-region pass, repeated (first run included: no warm-up caches).
  std::vector<double> ms;
  tuning::AnalyticalResult ar;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    ar = tuning::tune_analytical(cfg, as);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  const auto sa = metrics::summarize(ms);
  std::printf("analytical (threads %d): %d repetitions of 4 regions: median %.3f ms  p99 %.3f ms  max %.3f ms  mean %.3f ms\n", as.threads, reps,
              sa.median, sa.p99, sa.max, sa.mean);
  for (const auto& g : ar.regions)
    std::printf("  OA%d: Nc=%d Np=%d (%s) rho=%.6f\n", g.region, g.tuning.nc, g.tuning.np, g.np.rule.c_str(), g.rho);

  // PSO at its default budget.
  const auto t0 = std::chrono::steady_clock::now();
  const auto pr = tuning::run_pso(cfg, ps);
  const double pso_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("pso: population %d, iterations %d, seed %llu: %ld simulations on %d threads in %.1f ms (%.3f ms/simulation wall)\n",
              ps.population, ps.iterations, static_cast<unsigned long long>(ps.seed), pr.simulations, pr.threads, pso_ms,
              pso_ms / static_cast<double>(pr.simulations));
  std::printf("ratio: PSO wall / analytical median = %.0f x\n", pso_ms / sa.median);

  std::printf("closed loop on '%s' (cost = sum ITAE + %.0f * sum CSE + %.0f * QP failures):\n", cfg.scenario.name.c_str(),
              ps.cost.energy_weight, ps.cost.failure_penalty);
  report("analytical", cfg, ar.tuning);
  report("pso", cfg, pr.tuning);
  report("config", cfg, cfg.tuning);
  return 0;
}
