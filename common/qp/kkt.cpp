#include "qp/kkt.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tsmpc::qp {

double KktReport::max() const {
  return std::max({stationarity, primal_infeasibility, dual_infeasibility, complementarity});
}

KktReport check_kkt(const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& g,
                    const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& lb,
                    const Eigen::Ref<const Eigen::VectorXd>& ub, const Eigen::Ref<const Eigen::VectorXd>& x,
                    const Eigen::Ref<const Eigen::VectorXd>& y) {
  const Eigen::Index n = G.rows();
  const Eigen::Index m = A.rows();
  if (G.cols() != n || g.size() != n || x.size() != n || A.cols() != n || lb.size() != m || ub.size() != m ||
      y.size() != m) {
    throw std::invalid_argument("check_kkt: inconsistent sizes");
  }

  KktReport report;
  report.stationarity = (G * x + g - A.transpose() * y).lpNorm<Eigen::Infinity>();

  const Eigen::VectorXd ax = A * x;
  for (Eigen::Index i = 0; i < m; ++i) {
    const bool has_lb = std::isfinite(lb(i));
    const bool has_ub = std::isfinite(ub(i));
    if (has_lb) report.primal_infeasibility = std::max(report.primal_infeasibility, lb(i) - ax(i));
    if (has_ub) report.primal_infeasibility = std::max(report.primal_infeasibility, ax(i) - ub(i));

    // A positive multiplier pushes against the lower bound, a negative one against the upper bound;
    // a multiplier on an absent bound is a dual infeasibility, otherwise it must meet a tight bound.
    if (y(i) > 0.0) {
      if (has_lb) {
        report.complementarity = std::max(report.complementarity, y(i) * std::abs(ax(i) - lb(i)));
      } else {
        report.dual_infeasibility = std::max(report.dual_infeasibility, y(i));
      }
    } else if (y(i) < 0.0) {
      if (has_ub) {
        report.complementarity = std::max(report.complementarity, -y(i) * std::abs(ub(i) - ax(i)));
      } else {
        report.dual_infeasibility = std::max(report.dual_infeasibility, -y(i));
      }
    }
  }
  return report;
}

}  // namespace tsmpc::qp
