#pragma once
// The in-process TSMPC closed loop: the reference the distributed system is checked against.
// One step is exactly the sequence the services run, calling the same functions:
//   estimator: memberships(x(k)) -> mu(k)
//   worker j:  LocalMpc::update({x(k), x(k-1), u(k-1), y_des(k)}) -> u_j(k)
//   blender:   blend(mu(k), u_j(k)) -> u(k)
//   plant:     SimulatedPlant::advance(u(k)) -> x(k+1) and its measurement
// Deterministic: no clocks or threads influence the numbers (the plant's generators are seeded by
// the configuration).
#include <iosfwd>
#include <vector>

#include "control/blend.hpp"
#include "control/config.hpp"
#include "control/simulated_plant.hpp"

namespace tsmpc::control {

// A record keeps every step, so it holds the model's sizes on the heap: the loop's inline types
// are sized for the largest model (a step of them is 4.5 KB, a 30,000-step run 134 MB).

/// Memberships as recorded (control::Memberships, sized by the model).
struct MembershipRecord {
  Eigen::VectorXd theta;   ///< premise values z(x) (before clamping)
  Eigen::VectorXd mu;      ///< weights of the regions
  model::Clamped clamped;  ///< bit p: premise p was clamped
  bool outside() const { return clamped.any(); }
};

/// One local controller's answer as recorded (control::LocalControl).
struct LocalRecord {
  Eigen::VectorXd u, du;
  qp::QpStatus qp_status = qp::QpStatus::NotSetUp;
  int iterations = 0;
  double solve_us = 0.0;
  double objective = 0.0;
  double slack = 0.0;
};

/// The blend as recorded (control::BlendResult).
struct BlendRecord {
  Eigen::VectorXd u, du, weights;
  RegionMask regions_mask = 0;
  bool degraded = false;
  bool held = false;
};

/// Everything that happened at one sample.
struct StepRecord {
  int step = 0;
  double t = 0.0;
  Eigen::VectorXd x;            ///< x(k) as the loop received it (measured; the true state without sensor errors)
  Eigen::VectorXd x_prev;       ///< the loop's x(k-1) (x(0) at k = 0)
  Eigen::VectorXd x_true;       ///< the true x(k): indexes are computed on it
  Eigen::VectorXd disturbance;  ///< disturbance d(t_k) at the inputs
  Eigen::VectorXd torque;       ///< actuator output at t_k (delayed / lagged command)
  Eigen::VectorXd u_prev;       ///< u(k-1)
  Eigen::VectorXd y_des;        ///< y_des(k)
  MembershipRecord mem;         ///< weights used for u(k)
  std::vector<LocalRecord> local;    ///< each local controller's answer, region order
  std::vector<UpdateStatus> status;  ///< each local controller's status
  BlendRecord blend;            ///< u(k), applied over [t_k, t_k + Ts)
};

/// Replace region `tuning.region`'s controller from `step` on (a live swap, in-process).
struct TuningChange {
  int step = 0;
  RegionTuning tuning;
};

struct ClosedLoopOptions {
  std::vector<TuningChange> changes;  ///< scheduled controller swaps
  int steps = -1;                     ///< override scenario.steps when > 0
};

struct ClosedLoopResult {
  std::vector<StepRecord> steps;
  Eigen::VectorXd final_state;      ///< true x(N), after the last command
  long integrator_steps = 0;        ///< CVODE internal steps
};

/// One local controller per vertex, region order.
using Controllers = std::vector<std::unique_ptr<LocalMpc>>;

/// The local controllers of a tuning set, built and activated (not real-time).
Controllers make_controllers(const SystemConfig& cfg, const TuningSet& tuning);

/// Runs the scenario. Throws std::runtime_error if the plant integration fails.
ClosedLoopResult run_closed_loop(const SystemConfig& cfg, const TuningSet& tuning,
                                 const ClosedLoopOptions& options = {});
/// The same with controllers built by the caller (make_controllers), so many runs of one tuning
/// share the construction; each is activated first (the warm start is forgotten), and a swap in
/// options.changes replaces the caller's controller. Equal to the overload above, bit for bit.
ClosedLoopResult run_closed_loop(const SystemConfig& cfg, Controllers& controllers,
                                 const ClosedLoopOptions& options = {});

/// One CSV row per sample: step,t, the model's state names (as measured), u1..um, mu1..muV,
/// ydes1..ydes_ny, its premise names, outside, degraded, then per region the local command, its QP
/// status, iterations and solve time, then the true state (NAME_true), the disturbance d1..dm and the
/// actuator torque torque1..m. Full precision (round-trips doubles).
void write_csv(std::ostream& out, const ClosedLoopResult& r, const model::Model& m);

}  // namespace tsmpc::control
