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
  Eigen::Matrix<double, kNx + kNu, kNx + kNu> M = Eigen::Matrix<double, kNx + kNu, kNx + kNu>::Zero();
  M.topLeftCorner<kNx, kNx>() = m.A * Ts;
  M.topRightCorner<kNx, kNu>() = m.B * Ts;
  const Eigen::Matrix<double, kNx + kNu, kNx + kNu> E = M.exp();
  DiscreteModel d;
  d.Ad = E.topLeftCorner<kNx, kNx>();
  d.Bd = E.topRightCorner<kNx, kNu>();
  d.Cd = m.C;
  d.Ts = Ts;
  return d;
}

AugmentedModel augment(const DiscreteModel& d) {
  AugmentedModel a;
  a.A = Eigen::MatrixXd::Zero(kNa, kNa);
  a.A.topLeftCorner(kNx, kNx) = d.Ad;
  a.A.bottomLeftCorner(kNy, kNx) = d.Cd * d.Ad;
  a.A.bottomRightCorner(kNy, kNy).setIdentity();
  a.B = Eigen::MatrixXd::Zero(kNa, kNu);
  a.B.topRows(kNx) = d.Bd;
  a.B.bottomRows(kNy) = d.Cd * d.Bd;
  a.C = Eigen::MatrixXd::Zero(kNy, kNa);
  a.C.rightCols(kNy).setIdentity();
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
  StatePrediction s;
  s.Sx = Eigen::MatrixXd::Zero(kNx * np, kNx);
  s.Su = Eigen::MatrixXd::Zero(kNx * np, kNu * nc);
  // powers[p] = Am^p, partial[p] = sum_{q=0..p} Am^q Bm
  std::vector<Mat6> powers(np + 1);
  powers[0] = Mat6::Identity();
  for (int i = 1; i <= np; ++i) powers[i] = powers[i - 1] * d.Ad;
  std::vector<Mat63> partial(np);
  Mat6 sum_pow = Mat6::Zero();
  for (int p = 0; p < np; ++p) partial[p] = (p ? partial[p - 1] : Mat63::Zero()) + powers[p] * d.Bd;
  for (int l = 1; l <= np; ++l) {
    sum_pow += powers[l];
    s.Sx.middleRows((l - 1) * kNx, kNx) = sum_pow;
    for (int j = 0; j < std::min(l, nc); ++j) s.Su.block((l - 1) * kNx, j * kNu, kNx, kNu) = partial[l - 1 - j];
  }
  return s;
}

}  // namespace tsmpc::control
