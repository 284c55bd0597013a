#include "tuning/pso.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>

#include <fmt/format.h>
#include <limits>
#include <random>
#include <string>
#include <thread>

#include "control/closed_loop.hpp"
#include "tuning/sdp.hpp"

namespace tsmpc::tuning {

CostBreakdown closed_loop_cost(const control::SystemConfig& cfg, const control::TuningSet& tuning,
                               const CostSettings& c) {
  CostBreakdown b;
  control::ClosedLoopResult r;
  try {
    r = control::run_closed_loop(cfg, tuning);
  } catch (const std::exception&) {
    b.sim_failed = true;
    b.total = std::numeric_limits<double>::infinity();
    return b;
  }
  const double Ts = cfg.scenario.Ts;
  const int N = static_cast<int>(r.steps.size());
  const control::OutputMat C = cfg.model->C();  // y = C x, the model's outputs
  const int ny = cfg.model->ny(), nu = cfg.model->nu();
  b.itae.assign(static_cast<std::size_t>(ny), 0.0);
  b.cse.assign(static_cast<std::size_t>(nu), 0.0);
  for (int k = 0; k <= N; ++k) {
    const Eigen::VectorXd& x = k < N ? r.steps[static_cast<std::size_t>(k)].x_true : r.final_state;
    const Eigen::VectorXd yd = k < N ? r.steps[static_cast<std::size_t>(k)].y_des : Eigen::VectorXd(cfg.scenario.reference_at(N));
    control::OutputVec y;
    y.noalias() = C * x;
    for (int i = 0; i < ny; ++i) b.itae[static_cast<std::size_t>(i)] += Ts * (k * Ts) * std::abs(yd[i] - y[i]);
  }
  for (const auto& s : r.steps) {
    for (int i = 0; i < nu; ++i) b.cse[static_cast<std::size_t>(i)] += Ts * s.blend.u[i] * s.blend.u[i];
    for (const auto st : s.status)
      if (st != control::UpdateStatus::Ok) ++b.qp_failures;
  }
  b.total = c.failure_penalty * b.qp_failures;
  // The outputs' and the inputs' terms in index order (ny == nu for the quad-tilt-wing: pairwise).
  for (std::size_t i = 0; i < std::max(b.itae.size(), b.cse.size()); ++i)
    b.total += (i < b.itae.size() ? b.itae[i] : 0.0) + c.energy_weight * (i < b.cse.size() ? b.cse[i] : 0.0);
  if (!std::isfinite(b.total)) b.total = std::numeric_limits<double>::infinity();
  return b;
}

void validate(const PsoSettings& s) {
  const auto num = [](double v) { return fmt::format("{}", v); };
  if (s.population < 1) throw SettingsError("pso: population must be >= 1, got " + std::to_string(s.population));
  if (s.iterations < 0) throw SettingsError("pso: iterations must be >= 0, got " + std::to_string(s.iterations));
  if (!(s.log10_min < s.log10_max) || !std::isfinite(s.log10_min) || !std::isfinite(s.log10_max))
    throw SettingsError("pso: need finite log10_min < log10_max, got " + num(s.log10_min) + " and " + num(s.log10_max));
  if (s.nc < 1 || s.np <= s.nc)
    throw SettingsError("pso: need 1 <= nc < np, got nc " + std::to_string(s.nc) + ", np " + std::to_string(s.np));
  if (!(s.vmax_fraction > 0.0)) throw SettingsError("pso: vmax_fraction must be > 0, got " + num(s.vmax_fraction));
  if (s.threads < 0) throw SettingsError("pso: threads must be >= 0, got " + std::to_string(s.threads));
  if (!(s.inertia >= 0.0) || !(s.c1 >= 0.0) || !(s.c2 >= 0.0)) throw SettingsError("pso: w, c1, c2 must be >= 0");
}

control::TuningSet pso_tuning_set(const Eigen::VectorXd& x, int nc, int np, int nu, int nv) {
  control::TuningSet t;
  t.method = "pso";
  t.regions.resize(static_cast<std::size_t>(nv));
  for (int j = 0; j < nv; ++j) {
    auto& r = t.regions[static_cast<std::size_t>(j)];
    r.region = j + 1;
    r.nc = nc;
    r.np = np;
    r.lambda.resize(nu * nc);
    for (int m = 0; m < nc; ++m)
      for (int i = 0; i < nu; ++i) r.lambda[m * nu + i] = std::pow(10.0, x[j * nu + i]);
  }
  return t;
}

namespace {

// The particles (log10 lambda per region and input), their velocities and the bests.
struct Swarm {
  int nu = 0, nv = 0, D = 0;  // the model's inputs and vertices; D = nv * nu
  std::vector<Eigen::VectorXd> x, v, pbest;
  std::vector<double> pbest_cost;
  std::vector<CostBreakdown> cost;  // of x, after evaluate
  Eigen::VectorXd gbest;
  double gbest_cost = std::numeric_limits<double>::infinity();
  CostBreakdown gbest_breakdown;

  // Uniform positions in [lo, hi], velocities in [-vmax, vmax], drawn particle by particle.
  Swarm(const model::Model& m, int P, double lo, double hi, double vmax, std::mt19937_64& rng,
        std::uniform_real_distribution<double>& U01)
      : nu(m.nu()), nv(m.nv()), D(m.nu() * m.nv()), x(static_cast<std::size_t>(P)), v(static_cast<std::size_t>(P)),
        pbest_cost(static_cast<std::size_t>(P), std::numeric_limits<double>::infinity()),
        cost(static_cast<std::size_t>(P)) {
    for (std::size_t p = 0; p < x.size(); ++p) {
      x[p].resize(D);
      v[p].resize(D);
      for (int d = 0; d < D; ++d) x[p][d] = lo + (hi - lo) * U01(rng);
      for (int d = 0; d < D; ++d) v[p][d] = vmax * (2.0 * U01(rng) - 1.0);
    }
    pbest = x;
    gbest = x[0];
    gbest_breakdown.total = gbest_cost;
  }

  // The closed-loop cost of every particle, on `threads` threads.
  void evaluate(const control::SystemConfig& cfg, const PsoSettings& s, int threads) {
    const int P = static_cast<int>(x.size());
    std::atomic<int> next{0};
    auto work = [&]() {
      for (int p = next.fetch_add(1); p < P; p = next.fetch_add(1))
        cost[static_cast<std::size_t>(p)] =
            closed_loop_cost(cfg, pso_tuning_set(x[static_cast<std::size_t>(p)], s.nc, s.np, nu, nv), s.cost);
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
  }

  void update_bests() {
    for (std::size_t p = 0; p < x.size(); ++p) {
      const auto& c = cost[p];
      if (c.total < pbest_cost[p]) {
        pbest_cost[p] = c.total;
        pbest[p] = x[p];
      }
      if (c.total < gbest_cost) {
        gbest_cost = c.total;
        gbest = x[p];
        gbest_breakdown = c;
      }
    }
  }

  // One velocity and position update; a particle leaving [lo, hi] stops at the bound.
  void move(const PsoSettings& s, double lo, double hi, double vmax, std::mt19937_64& rng,
            std::uniform_real_distribution<double>& U01) {
    for (std::size_t p = 0; p < x.size(); ++p) {
      auto& xp = x[p];
      auto& vp = v[p];
      const auto& pb = pbest[p];
      for (int d = 0; d < D; ++d) {
        const double r1 = U01(rng), r2 = U01(rng);
        double vd = s.inertia * vp[d] + s.c1 * r1 * (pb[d] - xp[d]) + s.c2 * r2 * (gbest[d] - xp[d]);
        vd = std::clamp(vd, -vmax, vmax);
        double xd = xp[d] + vd;
        if (xd < lo) {
          xd = lo;
          vd = 0.0;
        } else if (xd > hi) {
          xd = hi;
          vd = 0.0;
        }
        xp[d] = xd;
        vp[d] = vd;
      }
    }
  }
};

}  // namespace

PsoResult run_pso(const control::SystemConfig& cfg, const PsoSettings& s,
                  const std::function<void(const PsoProgress&)>& progress) {
  validate(s);
  const auto t0 = std::chrono::steady_clock::now();
  const int P = s.population;
  const double lo = s.log10_min, hi = s.log10_max;
  const double vmax = s.vmax_fraction * (hi - lo);
  int threads = s.threads > 0 ? s.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, P);

  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  Swarm swarm(*cfg.model, P, lo, hi, vmax, rng, U01);
  PsoResult res;
  res.settings = s;
  res.threads = threads;
  auto iterate = [&](int it) {
    swarm.evaluate(cfg, s, threads);
    res.simulations += P;
    swarm.update_bests();
    res.history.push_back(swarm.gbest_cost);
    if (!progress) return;
    PsoProgress pr;
    pr.iteration = it;
    pr.iterations = s.iterations;
    pr.best_cost = swarm.gbest_cost;
    pr.evaluations = res.simulations;
    pr.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    progress(pr);
  };
  iterate(0);
  for (int it = 1; it <= s.iterations; ++it) {
    swarm.move(s, lo, hi, vmax, rng, U01);
    iterate(it);
  }
  if (!std::isfinite(swarm.gbest_cost)) throw TuningError("pso: every closed-loop simulation failed");
  res.best_log10 = swarm.gbest;
  res.best_cost = swarm.gbest_cost;
  res.best_breakdown = swarm.gbest_breakdown;
  res.tuning = pso_tuning_set(swarm.gbest, s.nc, s.np, swarm.nu, swarm.nv);
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace tsmpc::tuning
