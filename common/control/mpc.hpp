#pragma once
// One constrained local MPC of the TSMPC (paper sec. II, reference sec. 3): the condensed dense
// QP over dU = [du(k); ...; du(k+Nc-1)] with hard input and rate boxes over Nc and soft state
// boxes over Np (one slack s >= 0 with an exact linear and a small quadratic penalty, so the QP
// is feasible whenever u(k-1) is within its bounds), solved by qp::DenseQpSolver.
//
// Lifecycle (as ros2_control controllers): construct = configure (builds every matrix and
// factors the Hessian; not real-time), activate() (forgets the warm start; not real-time),
// update() (real-time: no allocation, no throw, returns a status).
//
// The problem is data (LocalMpcProblem); the solver is separate. The controller is a pure function
// of its input apart from the QP warm start, which changes iterations but not the solution.
#include <Eigen/Dense>
#include <cstdint>
#include <limits>
#include <memory>

#include "control/prediction.hpp"
#include "qp/dense_qp.hpp"

namespace tsmpc::control {

/// Box constraints of the paper (sec. II), sized by the model (nu, nx). Infinite entries of the
/// state bounds mean "no bound".
struct MpcBounds {
  InputVec u_min, u_max;    ///< input bounds, in the inputs' units
  InputVec du_min, du_max;  ///< rate bounds, input units per sample
  StateVec x_min, x_max;    ///< soft state bounds (+-inf: none)
  /// Bounds of a model with nu inputs and nx states that bound nothing of the state.
  static MpcBounds open_states(int nx, const InputVec& u_min, const InputVec& u_max, const InputVec& du_min,
                               const InputVec& du_max);
};

/// Penalty on the slack of the soft state constraints (halved-cost units: 1/2 q s^2 + l s).
struct SoftConstraintWeights {
  double linear = 1e3;     ///< l: exact-penalty weight; must exceed the constraints' multipliers
  double quadratic = 1e2;  ///< q: keeps the Hessian positive definite in the slack direction
};

/// Horizons and weights of one local controller (what a tuner produces).
struct RegionTuning {
  int region = 1;          ///< 1..V, the model's vertex (OA1..OA4 for the quad-tilt-wing)
  int nc = 5;              ///< control horizon
  int np = 29;             ///< prediction horizon, > nc
  Eigen::VectorXd lambda;  ///< diagonal of Rbar, n_in*Nc entries, each > 0
};

/// Everything that defines one local QP.
struct LocalMpcProblem {
  DiscreteModel model;         ///< ZOH vertex model at the sample time
  RegionTuning tuning;         ///< Nc, Np, lambda
  MpcBounds bounds;            ///< input, rate and soft state boxes
  SoftConstraintWeights soft;  ///< slack penalty
  double output_weight = 1.0;  ///< R1 = output_weight * I (the paper: R1 = I)
};

/// Input of one step: a worker is a pure function of it.
struct MpcInput {
  StateVec x;       ///< x(k)
  StateVec x_prev;  ///< x(k-1), for dx_m(k) = x(k) - x(k-1)
  InputVec u_prev;  ///< u(k-1), the command actually applied (the blend)
  OutputVec y_des;  ///< y_des(k), held over the horizon
};

/// Output of one step of one local controller.
struct LocalControl {
  InputVec u;   ///< u_j(k) = u(k-1) + du_j(k)
  InputVec du;  ///< first move du_j(k)
  qp::QpStatus qp_status = qp::QpStatus::NotSetUp;  ///< solver status of this step
  int iterations = 0;      ///< QP main-loop iterations
  double solve_us = 0.0;   ///< QP solve time, microseconds
  double objective = 0.0;  ///< QP objective (halved cost, without constants)
  double slack = 0.0;      ///< soft-constraint slack s (0 when no state bound is violated)
};

enum class UpdateStatus : std::uint8_t {
  Ok,            ///< QP solved, the first move is applied
  HeldQpFailed,  ///< QP not solved (infeasible or iteration cap): du = 0, u = u(k-1)
  RejectedInput, ///< NaN/Inf in the input, or sizes not the model's: du = 0, u = u(k-1), nothing computed
  NotActive,     ///< update() before activate()
};
const char* to_string(UpdateStatus s);

class LocalMpc {
 public:
  /// configure: validates the problem (throws std::invalid_argument naming the field), builds the
  /// condensed matrices and the solver. Not real-time.
  LocalMpc(const LocalMpcProblem& problem, const qp::QpSettings& qp_settings = {});

  /// Not real-time: resets the warm start and marks the controller active.
  void activate();
  void deactivate() { active_ = false; }
  bool active() const { return active_; }

  /// Real-time: one receding-horizon step. Never throws, never allocates.
  UpdateStatus update(const MpcInput& in, LocalControl& out);

  const LocalMpcProblem& problem() const { return problem_; }
  const AugmentedModel& augmented() const { return aug_; }
  const PredictionMatrices& prediction() const { return pred_; }
  /// QP data of the last update (for KKT checks and diagnostics).
  const Eigen::MatrixXd& hessian() const { return G_; }
  const Eigen::MatrixXd& constraint_matrix() const { return A_; }
  const Eigen::VectorXd& last_gradient() const { return g_; }
  const Eigen::VectorXd& last_lower() const { return lb_; }
  const Eigen::VectorXd& last_upper() const { return ub_; }
  const qp::DenseQpSolver& solver() const { return *solver_; }
  int num_soft_rows() const { return static_cast<int>(soft_component_.size()); }

 private:
  LocalMpcProblem problem_;
  AugmentedModel aug_;
  PredictionMatrices pred_;
  int n_du_ = 0;          // n_in * Nc
  bool has_slack_ = false;
  Eigen::MatrixXd G_, A_;
  Eigen::MatrixXd PhiT_F_;   // Phi' R1 F
  Eigen::MatrixXd PhiT_I_;   // Phi' R1 [I; ...; I]
  Eigen::MatrixXd Sx_rows_;  // rows of Sx of the bounded state components
  Eigen::VectorXi soft_component_;  // state component of each soft row pair
  Eigen::VectorXd g_, lb_, ub_;
  Eigen::VectorXd soft_offset_;  // Sx_rows_ dx_m(k), per step
  BoundedVec<kMaxStates + kMaxOutputs> xa_;  // [dx_m; y]
  StateVec dx_;
  std::unique_ptr<qp::DenseQpSolver> solver_;
  bool active_ = false;
};

/// Throws std::invalid_argument naming the field when bounds are inconsistent, not a number, or
/// not sized for nu inputs and nx states.
void validate(const MpcBounds& b, int nu, int nx);
/// Throws std::invalid_argument naming the field unless the tuning fits a model of nu inputs and
/// nv vertices (region 1..nv, Nc < Np, nu * Nc positive weights).
void validate(const RegionTuning& t, int nu, int nv);

}  // namespace tsmpc::control
