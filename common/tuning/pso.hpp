#pragma once
// The metaheuristic baseline of the paper (its ref. [15]): particle swarm optimisation of the
// lambda of all four local controllers, Nc and Np fixed (Table I: 5, 29), minimising a
// closed-loop cost on the nonlinear plant computed with the core's in-process closed loop
// (control::run_closed_loop; no second simulator).
//
// Variant: synchronous global-best PSO with constant inertia weight and acceleration
// coefficients equal to Clerc-Kennedy constriction (w = 0.7298, c1 = c2 = 1.49618), velocity
// clamped to vmax_fraction of the box width per dimension, positions clamped to the box (the
// clamped velocity component is zeroed). Search space: log10 lambda, 3 per region (one per
// input, repeated over the Nc moves), 12 dimensions.
//
// Reproducible: all random numbers come from one std::mt19937_64(seed), drawn in the main thread
// in a fixed order; the swarm's evaluations of one iteration run in parallel (each simulation is
// independent and deterministic), and pbest/gbest are updated afterwards in particle order, so
// the result does not depend on thread scheduling or the thread count.
#include <Eigen/Dense>
#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "control/config.hpp"

namespace tsmpc::tuning {

/// Closed-loop cost of one run of the configuration's scenario (docs/tuning.md):
///   J = sum_i ITAE_i + energy_weight * sum_i CSE_i + failure_penalty * (local QP steps not Ok)
///   ITAE_i = Ts sum_{k=0..N} t_k |y_des,i(k) - y_i(k)|   (y(N) from the final state)
///   CSE_i  = Ts sum_{k=0..N-1} u_i(k)^2                   (u in N m)
/// A run whose plant integration fails costs +inf.
struct CostSettings {
  double energy_weight = 10.0;   ///< weight of the control energy (1/(N^2 m^2 s))
  double failure_penalty = 1.0;  ///< per local controller step whose QP was not solved
};

struct CostBreakdown {
  double total = 0.0;
  std::vector<double> itae;  ///< per output
  std::vector<double> cse;   ///< per input
  int qp_failures = 0;
  bool sim_failed = false;
};

CostBreakdown closed_loop_cost(const control::SystemConfig& cfg, const control::TuningSet& tuning,
                               const CostSettings& c = {});

struct PsoSettings {
  int population = 20;         ///< particles
  int iterations = 50;         ///< swarm updates after the initial evaluation
  std::uint64_t seed = 1;      ///< std::mt19937_64 seed
  double log10_min = -3.0;     ///< lower bound of log10 lambda (every dimension)
  double log10_max = 3.0;      ///< upper bound of log10 lambda
  int nc = 5;                  ///< fixed control horizon (Table I)
  int np = 29;                 ///< fixed prediction horizon (Table I)
  double inertia = 0.7298;     ///< w
  double c1 = 1.49618;         ///< cognitive coefficient
  double c2 = 1.49618;         ///< social coefficient
  double vmax_fraction = 0.2;  ///< |v_d| <= vmax_fraction * (log10_max - log10_min)
  int threads = 0;             ///< evaluation threads (0 = std::thread::hardware_concurrency())
  CostSettings cost;
};

/// Throws TuningError naming the setting.
void validate(const PsoSettings& s);

struct PsoProgress {
  int iteration = 0;         ///< 0 = the initial swarm
  int iterations = 0;
  double best_cost = 0.0;
  long evaluations = 0;      ///< closed-loop simulations so far
  double elapsed_s = 0.0;
};

struct PsoResult {
  PsoSettings settings;
  control::TuningSet tuning;       ///< method "pso", the global best
  Eigen::VectorXd best_log10;      ///< 12 values, region-major: log10 lambda of region j, input i at 3 j + i
  double best_cost = 0.0;
  CostBreakdown best_breakdown;
  std::vector<double> history;     ///< global-best cost after iteration 0..iterations
  long simulations = 0;            ///< closed-loop simulations spent
  int threads = 0;                 ///< evaluation threads used
  double wall_time_s = 0.0;
};

/// The tuning set of a 12-vector of log10 lambda (each region's 3 values repeated over nc).
control::TuningSet pso_tuning_set(const Eigen::VectorXd& log10_lambda, int nc, int np, int nu, int nv);

PsoResult run_pso(const control::SystemConfig& cfg, const PsoSettings& s,
                  const std::function<void(const PsoProgress&)>& progress = {});

}  // namespace tsmpc::tuning
