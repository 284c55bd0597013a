// Dense strictly convex QP solver for the MPC:
//
//   minimise 1/2 x'Gx + g'x   subject to   lb <= A x <= ub   (row-wise)
//
// Why hand-written: Debian 12 packages no QP solver (no OSQP, qpOASES, quadprog, ...), and the
// MPC problems are small and dense (tens of variables, a few hundred rows), where a dual
// active-set method is fast and exact. This is the project's own implementation, written from
// the paper; no code is taken from QuadProg++, eiquadprog or any other project.
//
// Algorithm: Goldfarb & Idnani (1983), "A numerically stable dual method for solving strictly
// convex quadratic programs", Math. Programming 27:1-33. It starts at the unconstrained minimum
// x = -G^{-1} g, which is dual feasible, and repeatedly adds the most violated constraint, taking
// partial steps (dropping a constraint whose multiplier reaches zero) until the added one is
// tight. Rather than G it works with J = L^{-T} (G = L L') and keeps J' N = [R; 0] for the active
// normals N, updated by Givens rotations on add/drop. Equality rows (lb == ub) are added first
// and never dropped. Infeasibility is detected as an unbounded dual step.
//
// Complexity: set-up O(n^3) (Cholesky and L^{-1}); each main-loop iteration costs O(m n) for the
// constraint scan plus O(n^2) per add/drop. At most n constraints are active.
//
// Real-time properties: the constructor allocates every workspace; solve() performs no heap
// allocation, no exceptions and no I/O, and is bounded by settings.max_iterations. With
// warm_start, solve() first re-adds the previous solve's active set, which in a receding-horizon
// loop usually leaves zero or few main-loop iterations.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <vector>

namespace tsmpc::qp {

enum class QpStatus {
  Solved,         // x, y satisfy the KKT conditions within the tolerance
  Infeasible,     // the constraints admit no point (dual step unbounded); x, y are the last iterate
  MaxIterations,  // settings.max_iterations main-loop iterations ran out; x, y are the last iterate
  InvalidInput,   // NaN in g/lb/ub, lb > ub, lb = +inf, ub = -inf or wrong vector sizes; nothing solved
  NotSetUp,       // no solve has run yet (the default of QpInfo)
};

const char* to_string(QpStatus status);

struct QpSettings {
  int max_iterations = 500;  // main-loop iterations (constraint additions) before giving up
  double tolerance = 1e-10;  // a row is satisfied if violated by at most tolerance * (1 + |bound|);
                             // a normal n counts as linearly dependent on the active set when
                             // ||J2' n|| <= tolerance * ||J' n|| (J2: columns orthogonal to the active set)
  bool warm_start = true;    // re-add the previous Solved active set before the main loop
};

struct QpInfo {
  QpStatus status = QpStatus::NotSetUp;  // outcome of the solve
  double objective = 0.0;                // 1/2 x'Gx + g'x at the returned x
  double primal_residual = 0.0;          // max constraint violation of the returned x
  double dual_residual = 0.0;            // ||G x + g - A' y||_inf
  int iterations = 0;                    // main-loop iterations: each adds one violated constraint (with its drops)
  int warm_start_constraints = 0;        // inequality rows re-added from the previous active set before the main loop
  int active_constraints = 0;            // rows in the final active set (equalities included)
  double solve_time_us = 0.0;            // wall time of solve(), microseconds
};

class DenseQpSolver {
 public:
  // Not real-time: checks sizes and finiteness, factors G once (Cholesky) and allocates every
  // workspace. Throws std::invalid_argument if G is not symmetric positive definite, contains
  // non-finite entries, or A does not have G.rows() columns, or the settings are nonsensical.
  DenseQpSolver(const Eigen::MatrixXd& G, const Eigen::MatrixXd& A, QpSettings settings = {});

  // Real-time: no heap allocation. g has size n, lb and ub size m (entries may be -inf/+inf).
  QpInfo solve(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& lb,
               const Eigen::Ref<const Eigen::VectorXd>& ub);

  const Eigen::VectorXd& x() const { return x_; }  // primal solution of the last solve
  // Multipliers (size m): G x + g = A' y, y_i >= 0 at an active lower bound, y_i <= 0 at an active
  // upper bound, 0 when inactive.
  const Eigen::VectorXd& y() const { return y_; }
  void reset_warm_start() { prev_count_ = 0; }  // forget the active set

  int num_variables() const { return n_; }
  int num_constraints() const { return m_; }
  const QpSettings& settings() const { return settings_; }

 private:
  // Where each row stands in the current solve.
  enum class RowState : std::uint8_t { Inactive, ActiveLower, ActiveUpper, ActiveEquality, Redundant };
  enum class AddResult { Added, Dependent, Rejected };

  // Computes d = J' n, z = J2 J2' n and r = R^{-1} d(0:q) for the normal n = sign * a_row.
  // Returns ||d(q:n)||^2, or 0 if n is linearly dependent on the active normals.
  double compute_directions(int row, double sign);
  // Appends the row with multiplier `multiplier`, using the d of the last compute_directions().
  void add_active(int row, RowState state, double multiplier);
  // Removes the active constraint at position k and restores R to triangular form.
  void drop_active(int k);
  // Moves x by t along z and the multipliers by -t r (the step shared by every add variant).
  void take_step(double t);
  bool is_violated(int row, const Eigen::Ref<const Eigen::VectorXd>& lb,
                   const Eigen::Ref<const Eigen::VectorXd>& ub, double ax) const;
  void finish(QpInfo& info, const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& lb,
              const Eigen::Ref<const Eigen::VectorXd>& ub);
  // The steps of solve(). Each is false when the problem is found infeasible.
  bool valid_input(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& lb,
                   const Eigen::Ref<const Eigen::VectorXd>& ub) const;
  bool add_equalities(const Eigen::Ref<const Eigen::VectorXd>& lb, const Eigen::Ref<const Eigen::VectorXd>& ub);
  int add_warm_start(const Eigen::Ref<const Eigen::VectorXd>& lb, const Eigen::Ref<const Eigen::VectorXd>& ub);
  // The inactive row of the largest normalised violation (-1: none) and its side (+1 lower, -1 upper).
  int most_violated(const Eigen::Ref<const Eigen::VectorXd>& lb, const Eigen::Ref<const Eigen::VectorXd>& ub,
                    double& sign);
  bool add_violated(int p, double p_sign, const Eigen::Ref<const Eigen::VectorXd>& lb,
                    const Eigen::Ref<const Eigen::VectorXd>& ub);

  int n_ = 0;  // variables
  int m_ = 0;  // constraint rows
  QpSettings settings_;

  Eigen::MatrixXd G_;         // Hessian (symmetrised copy)
  Eigen::MatrixXd A_;         // A, column-major: the full scan A x is a sequence of axpys
  Eigen::MatrixXd At_;        // A' so that each constraint normal is a contiguous column
  Eigen::VectorXd row_norm_;  // ||a_i||, to rank violations independently of row scaling
  Eigen::MatrixXd J0_;        // L^{-T}, the starting J of every solve
  Eigen::MatrixXd J_;         // current J: J' N = [R; 0]
  Eigen::MatrixXd R_;         // upper triangular, top-left q x q in use

  Eigen::VectorXd x_;   // primal iterate / solution
  Eigen::VectorXd y_;   // multipliers per row
  Eigen::VectorXd ax_;  // A x
  bool ax_current_ = false;  // ax_ was computed at the present x_
  Eigen::VectorXd d_;   // J' n for the candidate normal
  Eigen::VectorXd z_;   // primal step direction
  Eigen::VectorXd r_;   // dual step direction, size n
  Eigen::VectorXd u_;   // multipliers of the active set, size n
  Eigen::VectorXd np_;  // candidate normal (sign * a_row)
  Eigen::VectorXd work_;  // scratch of size n

  Eigen::VectorXi active_row_;     // row index of each active constraint, in order of addition
  std::vector<RowState> state_;    // per row
  int q_ = 0;                      // number of active constraints

  Eigen::VectorXi prev_row_;                 // active inequality rows of the last Solved solve
  std::vector<RowState> prev_state_;         // their sides
  int prev_count_ = 0;
};

}  // namespace tsmpc::qp
