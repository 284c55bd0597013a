#include "control/mpc.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace tsmpc::control {

const char* to_string(UpdateStatus s) {
  switch (s) {
    case UpdateStatus::Ok: return "ok";
    case UpdateStatus::HeldQpFailed: return "held_qp_failed";
    case UpdateStatus::RejectedInput: return "rejected_input";
    case UpdateStatus::NotActive: return "not_active";
  }
  return "unknown";
}

MpcBounds MpcBounds::open_states(int nx, const InputVec& u_min, const InputVec& u_max, const InputVec& du_min,
                                 const InputVec& du_max) {
  const double inf = std::numeric_limits<double>::infinity();
  return {u_min, u_max, du_min, du_max, StateVec::Constant(nx, -inf), StateVec::Constant(nx, inf)};
}

void validate(const MpcBounds& b, int nu, int nx) {
  auto sized = [](const auto& v, int n, const char* name) {
    if (v.size() != n)
      throw std::invalid_argument(std::string("constraints.") + name + ": must have " + std::to_string(n) +
                                  " entries, got " + std::to_string(v.size()));
  };
  sized(b.u_min, nu, "u_min");
  sized(b.u_max, nu, "u_max");
  sized(b.du_min, nu, "du_min");
  sized(b.du_max, nu, "du_max");
  sized(b.x_min, nx, "x_min");
  sized(b.x_max, nx, "x_max");
  auto check = [](const auto& lo, const auto& hi, const char* name, bool allow_inf) {
    for (int i = 0; i < lo.size(); ++i) {
      const std::string key = std::string("constraints.") + name + "[" + std::to_string(i) + "]";
      if (std::isnan(lo[i]) || std::isnan(hi[i])) throw std::invalid_argument(key + ": NaN");
      if (!allow_inf && (!std::isfinite(lo[i]) || !std::isfinite(hi[i])))
        throw std::invalid_argument(key + ": must be finite");
      if (!(lo[i] < hi[i])) throw std::invalid_argument(key + ": min must be < max");
    }
  };
  check(b.u_min, b.u_max, "u_min/u_max", false);
  check(b.du_min, b.du_max, "du_min/du_max", false);
  check(b.x_min, b.x_max, "x_min/x_max", true);
  for (int i = 0; i < nu; ++i)
    if (b.du_min[i] > 0.0 || b.du_max[i] < 0.0)
      throw std::invalid_argument("constraints.du_min/du_max[" + std::to_string(i) +
                                  "]: must contain 0 so that holding the command is feasible");
}

void validate(const RegionTuning& t, int nu, int nv) {
  const std::string key = "tuning.region " + std::to_string(t.region);
  if (t.region < 1 || t.region > nv)
    throw std::invalid_argument(key + ": region must be 1.." + std::to_string(nv) + " (the model's vertices)");
  if (t.nc < 1) throw std::invalid_argument(key + ".nc: must be >= 1");
  if (t.np <= t.nc) throw std::invalid_argument(key + ".np: must be > nc (Nc < Np)");
  if (t.lambda.size() != nu * t.nc)
    throw std::invalid_argument(key + ".lambda: expected n_in*Nc = " + std::to_string(nu * t.nc) +
                                " values, got " + std::to_string(t.lambda.size()));
  for (int i = 0; i < t.lambda.size(); ++i)
    if (!std::isfinite(t.lambda[i]) || t.lambda[i] <= 0.0)
      throw std::invalid_argument(key + ".lambda[" + std::to_string(i) + "]: must be finite and > 0");
}

namespace {
void check_shapes(const DiscreteModel& md) {
  const auto nx = md.Ad.rows(), nu = md.Bd.cols(), ny = md.Cd.rows();
  if (md.Ad.cols() != nx || md.Bd.rows() != nx || md.Cd.cols() != nx || nx < 1 || nu < 1 || ny < 1)
    throw std::invalid_argument("mpc.model: Ad, Bd and Cd are not nx x nx, nx x nu and ny x nx");
}
}  // namespace

LocalMpc::LocalMpc(const LocalMpcProblem& problem, const qp::QpSettings& qp_settings)
    : problem_(problem) {
  check_shapes(problem.model);
  const int nx = static_cast<int>(problem.model.Ad.rows()), nu = static_cast<int>(problem.model.Bd.cols()),
            ny = static_cast<int>(problem.model.Cd.rows());
  validate(problem.bounds, nu, nx);
  validate(problem.tuning, nu, kMaxVertices);
  if (!(problem.output_weight > 0.0) || !std::isfinite(problem.output_weight))
    throw std::invalid_argument("mpc.output_weight: must be finite and > 0");
  if (!(problem.soft.linear >= 0.0) || !(problem.soft.quadratic > 0.0))
    throw std::invalid_argument("mpc.soft_constraints: linear >= 0 and quadratic > 0 required");
  const auto& t = problem.tuning;
  aug_ = augment(problem.model);
  pred_ = prediction_matrices(aug_, t.np, t.nc);
  n_du_ = nu * t.nc;
  const double q = problem.output_weight;

  // Soft rows: one pair (lower, upper) per bounded state component and predicted step.
  const auto& b = problem.bounds;
  std::vector<int> comps;
  for (int i = 0; i < nx; ++i)
    if (std::isfinite(b.x_min[i]) || std::isfinite(b.x_max[i])) comps.push_back(i);
  has_slack_ = !comps.empty();
  const int n = n_du_ + (has_slack_ ? 1 : 0);
  const int n_soft = static_cast<int>(comps.size()) * t.np;
  const int m = 2 * n_du_ + 2 * n_soft + (has_slack_ ? 1 : 0);

  G_ = Eigen::MatrixXd::Zero(n, n);
  G_.topLeftCorner(n_du_, n_du_) = q * pred_.Phi.transpose() * pred_.Phi + rbar(t.lambda);
  if (has_slack_) G_(n_du_, n_du_) = problem.soft.quadratic;
  PhiT_F_ = q * pred_.Phi.transpose() * pred_.F;
  Eigen::MatrixXd stacked_identity(ny * t.np, ny);
  for (int i = 0; i < t.np; ++i) stacked_identity.middleRows(i * ny, ny).setIdentity();
  PhiT_I_ = q * pred_.Phi.transpose() * stacked_identity;

  A_ = Eigen::MatrixXd::Zero(m, n);
  A_.topLeftCorner(n_du_, n_du_).setIdentity();  // rate box rows
  for (int i = 0; i < t.nc; ++i)                  // input box rows: u(k+i) - u(k-1) = sum du
    for (int j = 0; j <= i; ++j) A_.block(n_du_ + i * nu, j * nu, nu, nu).setIdentity();

  const StatePrediction sp = state_prediction(problem.model, t.np, t.nc);
  Sx_rows_.resize(n_soft, nx);
  soft_component_.resize(n_soft);
  int r = 0;
  for (int l = 0; l < t.np; ++l)
    for (int c : comps) {
      const int src = l * nx + c;
      Sx_rows_.row(r) = sp.Sx.row(src);
      soft_component_[r] = c;
      A_.block(2 * n_du_ + 2 * r, 0, 1, n_du_) = sp.Su.row(src);      // x + s >= x_min
      A_(2 * n_du_ + 2 * r, n_du_) = 1.0;
      A_.block(2 * n_du_ + 2 * r + 1, 0, 1, n_du_) = sp.Su.row(src);  // x - s <= x_max
      A_(2 * n_du_ + 2 * r + 1, n_du_) = -1.0;
      ++r;
    }
  if (has_slack_) A_(m - 1, n_du_) = 1.0;  // s >= 0

  g_ = Eigen::VectorXd::Zero(n);
  lb_ = Eigen::VectorXd::Zero(m);
  ub_ = Eigen::VectorXd::Zero(m);
  // Bounds that never change: rate boxes, the slack's sign, the open side of each soft row.
  for (int i = 0; i < t.nc; ++i) {
    lb_.segment(i * nu, nu) = b.du_min;
    ub_.segment(i * nu, nu) = b.du_max;
  }
  const double inf = std::numeric_limits<double>::infinity();
  for (int k = 0; k < n_soft; ++k) {
    ub_[2 * n_du_ + 2 * k] = inf;
    lb_[2 * n_du_ + 2 * k + 1] = -inf;
  }
  if (has_slack_) {
    g_[n_du_] = problem.soft.linear;
    lb_[m - 1] = 0.0;
    ub_[m - 1] = inf;
  }
  xa_.resize(nx + ny);
  dx_.resize(nx);
  soft_offset_.resize(n_soft);
  solver_ = std::make_unique<qp::DenseQpSolver>(G_, A_, qp_settings);
}

void LocalMpc::activate() {
  solver_->reset_warm_start();
  active_ = true;
}

UpdateStatus LocalMpc::update(const MpcInput& in, LocalControl& out) {
  const auto& md = problem_.model;
  const auto nx = md.Ad.rows(), nu = md.Bd.cols(), ny = md.Cd.rows();
  out.du.setZero(nu);
  if (in.u_prev.size() == nu) out.u = in.u_prev;
  else out.u.setZero(nu);
  out.iterations = 0;
  out.solve_us = 0.0;
  out.objective = 0.0;
  out.slack = 0.0;
  if (!active_) {
    out.qp_status = qp::QpStatus::NotSetUp;
    return UpdateStatus::NotActive;
  }
  if (in.x.size() != nx || in.x_prev.size() != nx || in.u_prev.size() != nu || in.y_des.size() != ny ||
      !in.x.allFinite() || !in.x_prev.allFinite() || !in.u_prev.allFinite() || !in.y_des.allFinite()) {
    out.qp_status = qp::QpStatus::InvalidInput;
    return UpdateStatus::RejectedInput;
  }
  const auto& b = problem_.bounds;
  const int nc = problem_.tuning.nc;

  dx_ = in.x - in.x_prev;
  xa_.head(nx) = dx_;
  xa_.tail(ny).noalias() = md.Cd * in.x;
  g_.head(n_du_).noalias() = PhiT_F_ * xa_;
  g_.head(n_du_).noalias() -= PhiT_I_ * in.y_des;
  for (int i = 0; i < nc; ++i) {
    lb_.segment(n_du_ + i * nu, nu) = b.u_min - in.u_prev;
    ub_.segment(n_du_ + i * nu, nu) = b.u_max - in.u_prev;
  }
  soft_offset_.noalias() = Sx_rows_ * dx_;  // one product for every soft row (a dot per row costs 3x)
  for (int r = 0; r < soft_component_.size(); ++r) {
    const int c = soft_component_[r];
    const double offset = in.x[c] + soft_offset_[r];
    lb_[2 * n_du_ + 2 * r] = b.x_min[c] - offset;
    ub_[2 * n_du_ + 2 * r + 1] = b.x_max[c] - offset;
  }

  const qp::QpInfo info = solver_->solve(g_, lb_, ub_);
  out.qp_status = info.status;
  out.iterations = info.iterations;
  out.solve_us = info.solve_time_us;
  if (info.status != qp::QpStatus::Solved) return UpdateStatus::HeldQpFailed;
  const Eigen::VectorXd& z = solver_->x();
  out.du = z.head(nu);
  out.u = in.u_prev + out.du;
  out.objective = info.objective;
  out.slack = has_slack_ ? z[n_du_] : 0.0;
  return UpdateStatus::Ok;
}

}  // namespace tsmpc::control
