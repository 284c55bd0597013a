#include "control/prediction.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <cmath>
#include <stdexcept>
#include <string>

namespace tsmpc::control {

DiscreteModel discretize_zoh(const LinearModel& m, double Ts) {
  if (!(Ts > 0.0) || !std::isfinite(Ts))
    throw std::invalid_argument("discretize_zoh: Ts must be finite and > 0, got " +
                                std::to_string(Ts));
  const auto nx = m.A.rows(), nu = m.B.cols();
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(nx + nu, nx + nu);
  M.topLeftCorner(nx, nx) = m.A * Ts;
  M.topRightCorner(nx, nu) = m.B * Ts;
  const Eigen::MatrixXd E = M.exp();
  DiscreteModel d;
  d.Ad = E.topLeftCorner(nx, nx);
  d.Bd = E.topRightCorner(nx, nu);
  d.Cd = m.C;
  d.Ts = Ts;
  return d;
}

AugmentedModel augment(const DiscreteModel& d) {
  const auto nx = d.Ad.rows(), nu = d.Bd.cols(), ny = d.Cd.rows(), na = nx + ny;
  AugmentedModel a;
  a.A = Eigen::MatrixXd::Zero(na, na);
  a.A.topLeftCorner(nx, nx) = d.Ad;
  a.A.bottomLeftCorner(ny, nx) = d.Cd * d.Ad;
  a.A.bottomRightCorner(ny, ny).setIdentity();
  a.B = Eigen::MatrixXd::Zero(na, nu);
  a.B.topRows(nx) = d.Bd;
  a.B.bottomRows(ny) = d.Cd * d.Bd;
  a.C = Eigen::MatrixXd::Zero(ny, na);
  a.C.rightCols(ny).setIdentity();
  return a;
}

static void check_horizons(int np, int nc) {
  if (nc < 1) throw std::invalid_argument("horizons: nc must be >= 1, got " + std::to_string(nc));
  if (np <= nc)
    throw std::invalid_argument("horizons: np must be > nc, got np=" + std::to_string(np) +
                                " nc=" + std::to_string(nc));
}

PredictionMatrices prediction_matrices(const AugmentedModel& a, int np, int nc) {
  check_horizons(np, nc);
  const int ny = static_cast<int>(a.C.rows()), nu = static_cast<int>(a.B.cols());
  PredictionMatrices p;
  p.np = np;
  p.nc = nc;
  p.F.resize(ny * np, a.A.cols());
  p.Phi = Eigen::MatrixXd::Zero(ny * np, nu * nc);
  // markov[i] = C A^i B, i = 0..np-1; CA^(i+1) for F.
  Eigen::MatrixXd Ai = Eigen::MatrixXd::Identity(a.A.rows(), a.A.cols());
  std::vector<Eigen::MatrixXd> markov(np);
  for (int i = 0; i < np; ++i) {
    markov[i] = a.C * Ai * a.B;
    Ai = Ai * a.A;
    p.F.middleRows(i * ny, ny) = a.C * Ai;
  }
  for (int i = 0; i < np; ++i)
    for (int j = 0; j <= std::min(i, nc - 1); ++j) p.Phi.block(i * ny, j * nu, ny, nu) = markov[i - j];
  return p;
}

Eigen::MatrixXd rbar(const Eigen::VectorXd& lambda) { return lambda.asDiagonal(); }

UnconstrainedGains unconstrained_gains(const AugmentedModel& a, const PredictionMatrices& p,
                                       const Eigen::VectorXd& lambda) {
  const int nu = static_cast<int>(a.B.cols()), ny = static_cast<int>(a.C.rows());
  if (lambda.size() != p.Phi.cols())
    throw std::invalid_argument("unconstrained_gains: lambda has " + std::to_string(lambda.size()) +
                                " entries, expected n_in*Nc = " + std::to_string(p.Phi.cols()));
  const Eigen::MatrixXd Hinv = p.Phi.transpose() * p.Phi + rbar(lambda);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(Hinv);
  Eigen::MatrixXd stacked_identity(ny * p.np, ny);
  for (int i = 0; i < p.np; ++i) stacked_identity.middleRows(i * ny, ny).setIdentity();
  UnconstrainedGains g;
  g.K_mpc = ldlt.solve(p.Phi.transpose() * p.F).topRows(nu);
  g.K_y = ldlt.solve(p.Phi.transpose() * stacked_identity).topRows(nu);
  g.closed_loop = a.A - a.B * g.K_mpc;
  g.eigenvalues = g.closed_loop.eigenvalues();
  g.spectral_radius = g.eigenvalues.cwiseAbs().maxCoeff();
  return g;
}

StatePrediction state_prediction(const DiscreteModel& d, int np, int nc) {
  check_horizons(np, nc);
  const auto nx = d.Ad.rows(), nu = d.Bd.cols();
  StatePrediction s;
  s.Sx = Eigen::MatrixXd::Zero(nx * np, nx);
  s.Su = Eigen::MatrixXd::Zero(nx * np, nu * nc);
  // powers[p] = Am^p, partial[p] = sum_{q=0..p} Am^q Bm
  std::vector<Eigen::MatrixXd> powers(np + 1);
  powers[0] = Eigen::MatrixXd::Identity(nx, nx);
  for (int i = 1; i <= np; ++i) powers[i] = powers[i - 1] * d.Ad;
  std::vector<Eigen::MatrixXd> partial(np);
  Eigen::MatrixXd sum_pow = Eigen::MatrixXd::Zero(nx, nx);
  for (int p = 0; p < np; ++p) partial[p] = (p ? partial[p - 1] : Eigen::MatrixXd::Zero(nx, nu)) + powers[p] * d.Bd;
  for (int l = 1; l <= np; ++l) {
    sum_pow += powers[l];
    s.Sx.middleRows((l - 1) * nx, nx) = sum_pow;
    for (int j = 0; j < std::min(l, nc); ++j) s.Su.block((l - 1) * nx, j * nu, nx, nu) = partial[l - 1 - j];
  }
  return s;
}

}  // namespace tsmpc::control
