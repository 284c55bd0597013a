// Independent KKT residuals for  min 1/2 x'Gx + g'x  s.t.  lb <= A x <= ub.
//
// This is the test oracle for the QP solver and for MPC problems built on it, so it shares no
// code with the solver: plain Eigen expressions, allocation allowed. Multiplier convention as in
// DenseQpSolver::y(): G x + g = A' y, y_i >= 0 at an active lower bound, y_i <= 0 at an active
// upper bound. Infinite bounds mean "absent"; lb_i == ub_i is an equality (y_i of either sign).
#pragma once

#include <Eigen/Dense>

namespace tsmpc::qp {

struct KktReport {
  double stationarity = 0.0;          // ||G x + g - A' y||_inf
  double primal_infeasibility = 0.0;  // max_i of (lb_i - a_i x)_+ and (a_i x - ub_i)_+
  double dual_infeasibility = 0.0;    // max sign violation of y (y_i > 0 needs a finite lb_i, y_i < 0 a finite ub_i)
  double complementarity = 0.0;       // max_i |y_i| times the slack of the bound that sign of y_i refers to
  double max() const;                 // largest of the four residuals
};

KktReport check_kkt(const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& g,
                    const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& lb,
                    const Eigen::Ref<const Eigen::VectorXd>& ub, const Eigen::Ref<const Eigen::VectorXd>& x,
                    const Eigen::Ref<const Eigen::VectorXd>& y);

}  // namespace tsmpc::qp
