#include "qp/dense_qp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace tsmpc::qp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Givens rotation [c s; -s c] that maps (a, b) to (hypot(a, b), 0).
struct Givens {
  double c = 1.0;
  double s = 0.0;
};

Givens make_givens(double a, double b) {
  const double h = std::hypot(a, b);
  if (h == 0.0) return {};
  return {a / h, b / h};
}

// Applies the rotation to columns i and k of M (M.col(i) <- c Mi + s Mk, M.col(k) <- -s Mi + c Mk).
void rotate_columns(Eigen::MatrixXd& M, Eigen::Index i, Eigen::Index k, const Givens& rot) {
  for (Eigen::Index row = 0; row < M.rows(); ++row) {
    const double a = M(row, i);
    const double b = M(row, k);
    M(row, i) = rot.c * a + rot.s * b;
    M(row, k) = -rot.s * a + rot.c * b;
  }
}

}  // namespace

const char* to_string(QpStatus status) {
  switch (status) {
    case QpStatus::Solved: return "Solved";
    case QpStatus::Infeasible: return "Infeasible";
    case QpStatus::MaxIterations: return "MaxIterations";
    case QpStatus::InvalidInput: return "InvalidInput";
    case QpStatus::NotSetUp: return "NotSetUp";
  }
  return "Unknown";
}

DenseQpSolver::DenseQpSolver(const Eigen::MatrixXd& G, const Eigen::MatrixXd& A, QpSettings settings)
    : n_(static_cast<int>(G.rows())), m_(static_cast<int>(A.rows())), settings_(settings) {
  if (G.rows() == 0 || G.rows() != G.cols()) throw std::invalid_argument("DenseQpSolver: G must be square, n >= 1");
  if (A.cols() != G.cols()) throw std::invalid_argument("DenseQpSolver: A must have as many columns as G");
  if (!G.allFinite() || !A.allFinite()) throw std::invalid_argument("DenseQpSolver: G and A must be finite");
  if (settings.max_iterations < 0 || !(settings.tolerance > 0.0)) {
    throw std::invalid_argument("DenseQpSolver: need max_iterations >= 0 and tolerance > 0");
  }
  // LLT reads only one triangle, so an asymmetric G would be silently misread; allow rounding only.
  const double scale = std::max(1.0, G.cwiseAbs().maxCoeff());
  if ((G - G.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
    throw std::invalid_argument("DenseQpSolver: G must be symmetric");
  }
  G_ = 0.5 * (G + G.transpose());
  const Eigen::LLT<Eigen::MatrixXd> llt(G_);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("DenseQpSolver: G must be positive definite");

  const Eigen::MatrixXd L_inv = llt.matrixL().solve(Eigen::MatrixXd::Identity(n_, n_));
  J0_ = L_inv.transpose();
  J_ = J0_;
  R_ = Eigen::MatrixXd::Zero(n_, n_);

  A_ = A;
  At_ = A.transpose();
  row_norm_ = At_.colwise().norm().transpose();
  for (int i = 0; i < m_; ++i) {
    if (row_norm_(i) == 0.0) row_norm_(i) = 1.0;  // an all-zero row only ranks by raw violation
  }

  x_ = Eigen::VectorXd::Zero(n_);
  y_ = Eigen::VectorXd::Zero(m_);
  ax_ = Eigen::VectorXd::Zero(m_);
  d_ = Eigen::VectorXd::Zero(n_);
  z_ = Eigen::VectorXd::Zero(n_);
  r_ = Eigen::VectorXd::Zero(n_);
  u_ = Eigen::VectorXd::Zero(n_);
  np_ = Eigen::VectorXd::Zero(n_);
  work_ = Eigen::VectorXd::Zero(n_);
  active_row_ = Eigen::VectorXi::Zero(n_);
  state_.assign(static_cast<std::size_t>(m_), RowState::Inactive);
  prev_row_ = Eigen::VectorXi::Zero(n_);
  prev_state_.assign(static_cast<std::size_t>(n_), RowState::Inactive);
}

double DenseQpSolver::compute_directions(int row, double sign) {
  np_ = sign * At_.col(row);
  d_.noalias() = J_.transpose() * np_;
  const int free_dims = n_ - q_;
  double d2_sq = 0.0;
  if (free_dims > 0) {
    d2_sq = d_.tail(free_dims).squaredNorm();
    z_.noalias() = J_.rightCols(free_dims) * d_.tail(free_dims);
  } else {
    z_.setZero();
  }
  // r = R^{-1} d(0:q) by back substitution.
  for (int i = q_ - 1; i >= 0; --i) {
    double sum = d_(i);
    for (int j = i + 1; j < q_; ++j) sum -= R_(i, j) * r_(j);
    r_(i) = sum / R_(i, i);
  }
  // The normal is in the span of the active normals when its part in the complement vanishes.
  const double tol = settings_.tolerance;
  if (d2_sq <= tol * tol * d_.squaredNorm()) return 0.0;
  return d2_sq;
}

void DenseQpSolver::add_active(int row, RowState state, double multiplier) {
  // Rotate d(q:n) onto d(q) from the bottom up; the rotations touch only J's complement columns,
  // so the existing R is unchanged and the new R column is d(0:q+1).
  for (int i = n_ - 1; i > q_; --i) {
    const Givens rot = make_givens(d_(i - 1), d_(i));
    d_(i - 1) = rot.c * d_(i - 1) + rot.s * d_(i);
    d_(i) = 0.0;
    rotate_columns(J_, i - 1, i, rot);
  }
  R_.col(q_).head(q_ + 1) = d_.head(q_ + 1);
  active_row_(q_) = row;
  u_(q_) = multiplier;
  state_[static_cast<std::size_t>(row)] = state;
  ++q_;
}

void DenseQpSolver::drop_active(int k) {
  state_[static_cast<std::size_t>(active_row_(k))] = RowState::Inactive;
  for (int j = k; j < q_ - 1; ++j) {
    R_.col(j).head(q_) = R_.col(j + 1).head(q_);
    active_row_(j) = active_row_(j + 1);
    u_(j) = u_(j + 1);
  }
  // R is now upper Hessenberg from column k on; chase the subdiagonal away.
  for (int j = k; j < q_ - 1; ++j) {
    const Givens rot = make_givens(R_(j, j), R_(j + 1, j));
    R_(j, j) = rot.c * R_(j, j) + rot.s * R_(j + 1, j);
    R_(j + 1, j) = 0.0;
    for (int c = j + 1; c < q_ - 1; ++c) {
      const double a = R_(j, c);
      const double b = R_(j + 1, c);
      R_(j, c) = rot.c * a + rot.s * b;
      R_(j + 1, c) = -rot.s * a + rot.c * b;
    }
    rotate_columns(J_, j, j + 1, rot);
  }
  --q_;
}

void DenseQpSolver::take_step(double t) {
  if (t != 0.0) {
    x_.noalias() += t * z_;
    ax_current_ = false;
  }
  u_.head(q_).noalias() -= t * r_.head(q_);
}

bool DenseQpSolver::is_violated(int row, const Eigen::Ref<const Eigen::VectorXd>& lb,
                                const Eigen::Ref<const Eigen::VectorXd>& ub, double ax) const {
  const double tol = settings_.tolerance;
  return (lb(row) - ax > tol * (1.0 + std::abs(lb(row)))) || (ax - ub(row) > tol * (1.0 + std::abs(ub(row))));
}

// Reject input the algorithm cannot give a meaning to (NaN fails every comparison below).
bool DenseQpSolver::valid_input(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& lb,
                                const Eigen::Ref<const Eigen::VectorXd>& ub) const {
  if (g.size() != n_ || lb.size() != m_ || ub.size() != m_ || !g.allFinite()) return false;
  // Non-short-circuit & so that the scan vectorises; lb <= ub is false when either is NaN.
  bool valid = true;
  for (int i = 0; i < m_; ++i) valid &= (lb(i) <= ub(i)) & (lb(i) < kInf) & (ub(i) > -kInf);
  return valid;
}

// Equalities first: they are always active. Their step length may have either sign and their
// multipliers are free, so no dual feasibility test applies.
bool DenseQpSolver::add_equalities(const Eigen::Ref<const Eigen::VectorXd>& lb,
                                   const Eigen::Ref<const Eigen::VectorXd>& ub) {
  for (int i = 0; i < m_; ++i) {
    if (lb(i) != ub(i)) continue;
    const double d2_sq = compute_directions(i, 1.0);
    const double s = At_.col(i).dot(x_) - lb(i);
    if (d2_sq == 0.0) {
      if (std::abs(s) <= settings_.tolerance * (1.0 + std::abs(lb(i)))) {
        state_[static_cast<std::size_t>(i)] = RowState::Redundant;  // implied by earlier equalities
        continue;
      }
      return false;  // contradicts earlier equalities
    }
    const double t = -s / d2_sq;
    take_step(t);
    add_active(i, RowState::ActiveEquality, t);
  }
  return true;
}

// Warm start: re-add the previous active inequalities as full steps. Each is kept only if it is
// independent and every multiplier stays non-negative, so (x, active set) remains an optimal
// pair for the subproblem and the main loop proceeds exactly as from a cold start. Returns how
// many were kept.
int DenseQpSolver::add_warm_start(const Eigen::Ref<const Eigen::VectorXd>& lb,
                                  const Eigen::Ref<const Eigen::VectorXd>& ub) {
  int kept = 0;
  for (int k = 0; k < prev_count_ && q_ < n_; ++k) {
    const int i = prev_row_(k);
    const RowState side = prev_state_[static_cast<std::size_t>(k)];
    if (lb(i) == ub(i)) continue;  // now an equality, already handled
    const bool lower = side == RowState::ActiveLower;
    const double bound = lower ? lb(i) : ub(i);
    if (!std::isfinite(bound)) continue;
    const double sign = lower ? 1.0 : -1.0;
    const double d2_sq = compute_directions(i, sign);
    if (d2_sq == 0.0) continue;
    const double t = -sign * (At_.col(i).dot(x_) - bound) / d2_sq;
    if (t < 0.0) continue;  // slack at this point: its multiplier would be negative
    bool dual_feasible = true;
    for (int j = 0; j < q_ && dual_feasible; ++j) {
      dual_feasible = state_[static_cast<std::size_t>(active_row_(j))] == RowState::ActiveEquality ||
                      u_(j) - t * r_(j) >= 0.0;
    }
    if (!dual_feasible) continue;
    take_step(t);
    add_active(i, side, t);
    ++kept;
  }
  return kept;
}

int DenseQpSolver::most_violated(const Eigen::Ref<const Eigen::VectorXd>& lb,
                                 const Eigen::Ref<const Eigen::VectorXd>& ub, double& sign) {
  ax_.noalias() = A_ * x_;
  ax_current_ = true;
  int p = -1;
  double worst = 0.0;
  for (int i = 0; i < m_; ++i) {
    // A row inside its bounds is never violated (tolerance > 0): skip the exact test for it.
    if (lb(i) <= ax_(i) && ax_(i) <= ub(i)) continue;
    if (state_[static_cast<std::size_t>(i)] != RowState::Inactive || !is_violated(i, lb, ub, ax_(i))) continue;
    const bool below = lb(i) > ax_(i);
    const double violation = (below ? lb(i) - ax_(i) : ax_(i) - ub(i)) / row_norm_(i);
    if (violation > worst) {
      worst = violation;
      p = i;
      sign = below ? 1.0 : -1.0;
    }
  }
  return p;
}

// Adds the violated constraint p, in the form sign * a_p' x >= bound_p, dropping active ones
// whose multiplier reaches zero on the way; u_p is its multiplier while it is added.
bool DenseQpSolver::add_violated(int p, double p_sign, const Eigen::Ref<const Eigen::VectorXd>& lb,
                                 const Eigen::Ref<const Eigen::VectorXd>& ub) {
  const double bound = p_sign > 0.0 ? lb(p) : ub(p);
  double u_p = 0.0;
  for (;;) {
    const double d2_sq = compute_directions(p, p_sign);
    const double s = p_sign * (At_.col(p).dot(x_) - bound);  // < 0 while violated
    // Full step makes p tight; partial step stops where an active multiplier reaches zero.
    const double t_full = d2_sq > 0.0 ? std::max(0.0, -s / d2_sq) : kInf;
    double t_partial = kInf;
    int k_drop = -1;
    for (int j = 0; j < q_; ++j) {
      if (r_(j) <= 0.0 || state_[static_cast<std::size_t>(active_row_(j))] == RowState::ActiveEquality) continue;
      const double t = u_(j) / r_(j);
      if (t < t_partial) {
        t_partial = t;
        k_drop = j;
      }
    }
    if (t_full == kInf && t_partial == kInf) return false;  // dual step unbounded: no point satisfies p
    if (t_full == kInf) {  // p is dependent on the active set: step in dual space only
      u_.head(q_).noalias() -= t_partial * r_.head(q_);
      u_p += t_partial;
      drop_active(k_drop);
      continue;
    }
    const double t = std::min(t_full, t_partial);
    take_step(t);
    u_p += t;
    if (t_full <= t_partial) {
      add_active(p, p_sign > 0.0 ? RowState::ActiveLower : RowState::ActiveUpper, u_p);
      return true;
    }
    drop_active(k_drop);
  }
}

QpInfo DenseQpSolver::solve(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& lb,
                            const Eigen::Ref<const Eigen::VectorXd>& ub) {
  const auto start = std::chrono::steady_clock::now();
  QpInfo info;
  auto elapsed_us = [&start] {
    return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  };
  if (!valid_input(g, lb, ub)) {
    info.status = QpStatus::InvalidInput;
    info.solve_time_us = elapsed_us();
    return info;
  }

  // Unconstrained minimum x = -G^{-1} g = -J0 J0' g, with an empty active set.
  J_ = J0_;
  q_ = 0;
  std::fill(state_.begin(), state_.end(), RowState::Inactive);
  work_.noalias() = J0_.transpose() * g;
  x_.noalias() = -J0_ * work_;
  ax_current_ = false;
  if (!add_equalities(lb, ub)) {
    info.status = QpStatus::Infeasible;
    finish(info, g, lb, ub);
    info.solve_time_us = elapsed_us();
    return info;
  }
  if (settings_.warm_start) info.warm_start_constraints = add_warm_start(lb, ub);

  // Main loop: add the most violated constraint until none is.
  info.status = QpStatus::MaxIterations;
  for (;;) {
    double p_sign = 0.0;
    const int p = most_violated(lb, ub, p_sign);
    if (p < 0) {
      info.status = QpStatus::Solved;
      break;
    }
    if (info.iterations >= settings_.max_iterations) break;  // status stays MaxIterations
    ++info.iterations;
    if (!add_violated(p, p_sign, lb, ub)) {
      info.status = QpStatus::Infeasible;
      break;
    }
  }
  finish(info, g, lb, ub);
  info.solve_time_us = elapsed_us();
  return info;
}

void DenseQpSolver::finish(QpInfo& info, const Eigen::Ref<const Eigen::VectorXd>& g,
                           const Eigen::Ref<const Eigen::VectorXd>& lb, const Eigen::Ref<const Eigen::VectorXd>& ub) {
  // Multipliers per row: the GI multiplier u >= 0 belongs to the normal +a (lower) or -a (upper).
  y_.setZero();
  for (int j = 0; j < q_; ++j) {
    const int i = active_row_(j);
    y_(i) = state_[static_cast<std::size_t>(i)] == RowState::ActiveUpper ? -u_(j) : u_(j);
  }

  // Only a solved active set is a sensible starting guess for the next problem.
  prev_count_ = 0;
  if (info.status == QpStatus::Solved) {
    for (int j = 0; j < q_; ++j) {
      const RowState state = state_[static_cast<std::size_t>(active_row_(j))];
      if (state == RowState::ActiveEquality) continue;
      prev_row_(prev_count_) = active_row_(j);
      prev_state_[static_cast<std::size_t>(prev_count_)] = state;
      ++prev_count_;
    }
  }

  work_.noalias() = G_ * x_;
  info.objective = 0.5 * x_.dot(work_) + g.dot(x_);
  work_ += g;
  for (int j = 0; j < q_; ++j) {  // A' y: only the active rows have a non-zero multiplier
    const int i = active_row_(j);
    work_.noalias() -= y_(i) * At_.col(i);
  }
  info.dual_residual = work_.lpNorm<Eigen::Infinity>();

  // The main loop's last scan computed A x at this very x unless a step came after it.
  if (!ax_current_) ax_.noalias() = A_ * x_;
  double violation = 0.0;
  for (int i = 0; i < m_; ++i) {
    violation = std::max({violation, lb(i) - ax_(i), ax_(i) - ub(i)});
  }
  info.primal_residual = violation;
  info.active_constraints = q_;
}

}  // namespace tsmpc::qp
