// ZOH, augmented model, F/Phi, state prediction and unconstrained gains against direct simulation.
#include <gtest/gtest.h>

#include <random>

#include "control/prediction.hpp"

using namespace tsmpc::control;

namespace {
LinearModel vertex(int j) { return vertex_models(VehicleParams{}, PremiseBounds{})[j]; }

// Linear ODE x_dot = A x + B u integrated by fine RK4: independent of the matrix exponential.
Vec6 rk4_linear(const LinearModel& m, Vec6 x, const Vec3& u, double dt, int n) {
  const double h = dt / n;
  auto f = [&](const Vec6& v) -> Vec6 { return m.A * v + m.B * u; };
  for (int i = 0; i < n; ++i) {
    const Vec6 k1 = f(x), k2 = f(x + 0.5 * h * k1), k3 = f(x + 0.5 * h * k2), k4 = f(x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}
}  // namespace

TEST(Discretize, ZohMatchesFineRk4) {
  for (int j = 0; j < kRegions; ++j) {
    const LinearModel m = vertex(j);
    const DiscreteModel d = discretize_zoh(m, 0.1);
    for (int c = 0; c < kNx; ++c) {  // columns of Ad: free response from unit states
      const Vec6 e = Vec6::Unit(c);
      EXPECT_LT((d.Ad * e - rk4_linear(m, e, Vec3::Zero(), 0.1, 1000)).norm(), 1e-12);
    }
    for (int c = 0; c < kNu; ++c) {  // columns of Bd: response to a held unit input from rest
      const Vec3 u = Vec3::Unit(c);
      EXPECT_LT((d.Bd * u - rk4_linear(m, Vec6::Zero(), u, 0.1, 1000)).norm(), 1e-11);
    }
  }
}

TEST(Discretize, RejectsBadSampleTime) {
  EXPECT_THROW(discretize_zoh(vertex(0), 0.0), std::invalid_argument);
  EXPECT_THROW(discretize_zoh(vertex(0), -0.1), std::invalid_argument);
}

TEST(Augmented, MatchesIncrementalFormOfThePlantModel) {
  const DiscreteModel d = discretize_zoh(vertex(3), 0.1);
  const AugmentedModel a = augment(d);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0, 0.1);
  Vec6 x_prev, x;
  for (auto& v : x_prev) v = n(rng);
  Vec3 u_prev(n(rng), n(rng), n(rng));
  x = d.Ad * x_prev + d.Bd * u_prev;
  Eigen::VectorXd xa(kNa);
  xa << x - x_prev, d.Cd * x;
  for (int k = 0; k < 20; ++k) {
    const Vec3 u = u_prev + Vec3(n(rng), n(rng), n(rng));
    const Vec6 x_next = d.Ad * x + d.Bd * u;
    xa = a.A * xa + a.B * (u - u_prev);
    EXPECT_LT((xa.head(kNx) - (x_next - x)).norm(), 1e-13);
    EXPECT_LT((a.C * xa - d.Cd * x_next).norm(), 1e-13);
    x = x_next;
    u_prev = u;
  }
}

TEST(Prediction, FAndPhiMatchMultiStepSimulation) {
  const AugmentedModel a = augment(discretize_zoh(vertex(1), 0.1));
  const int np = 29, nc = 5;
  const PredictionMatrices p = prediction_matrices(a, np, nc);
  ASSERT_EQ(p.F.rows(), kNy * np);
  ASSERT_EQ(p.Phi.cols(), kNu * nc);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd xa(kNa), dU(kNu * nc);
    for (auto& v : xa) v = n(rng);
    for (auto& v : dU) v = n(rng);
    Eigen::VectorXd Y(kNy * np), x = xa;
    for (int l = 0; l < np; ++l) {
      const Eigen::VectorXd du = l < nc ? Eigen::VectorXd(dU.segment(l * kNu, kNu)) : Eigen::VectorXd::Zero(kNu);
      x = a.A * x + a.B * du;
      Y.segment(l * kNy, kNy) = a.C * x;
    }
    EXPECT_LT((p.F * xa + p.Phi * dU - Y).norm(), 1e-10 * (1 + Y.norm()));
  }
  EXPECT_THROW(prediction_matrices(a, 5, 5), std::invalid_argument);
}

TEST(Prediction, StatePredictionMatchesSimulation) {
  const DiscreteModel d = discretize_zoh(vertex(2), 0.1);
  const int np = 12, nc = 4;
  const StatePrediction sp = state_prediction(d, np, nc);
  Vec6 x_prev, x;
  x_prev << 0.1, 0.2, -0.1, 0.3, 0.0, -0.2;
  x = d.Ad * x_prev + d.Bd * Vec3(0.01, 0.0, -0.01);
  Eigen::VectorXd dU(kNu * nc);
  dU << 0.01, -0.02, 0.005, 0.003, 0.0, -0.01, 0.02, 0.01, 0.0, -0.004, 0.002, 0.001;
  Vec3 u(0.01, 0.0, -0.01);
  Vec6 xs = x;
  for (int l = 1; l <= np; ++l) {
    if (l - 1 < nc) u += dU.segment<kNu>((l - 1) * kNu);
    xs = d.Ad * xs + d.Bd * u;
    Vec6 pred = x + sp.Sx.middleRows((l - 1) * kNx, kNx) * (x - x_prev) + sp.Su.middleRows((l - 1) * kNx, kNx) * dU;
    EXPECT_LT((pred - xs).norm(), 1e-12) << "l=" << l;
  }
}

TEST(Gains, UnconstrainedLawMatchesBatchLeastSquares) {
  const AugmentedModel a = augment(discretize_zoh(vertex(0), 0.1));
  const int np = 29, nc = 5;
  const PredictionMatrices p = prediction_matrices(a, np, nc);
  const Eigen::VectorXd lambda = Eigen::VectorXd::Constant(kNu * nc, 0.3);
  const UnconstrainedGains g = unconstrained_gains(a, p, lambda);
  Eigen::VectorXd xa(kNa);
  xa << 0.01, 0.02, -0.01, 0.0, 0.03, 0.01, 0.2, -0.1, 0.4;
  const Eigen::Vector3d ydes(0.6, 0.5, 1.0);
  // Independent: minimise |Rs - F xa - Phi dU|^2 + dU' R dU as a stacked least-squares problem.
  Eigen::MatrixXd Mls(kNy * np + kNu * nc, kNu * nc);
  Mls << p.Phi, Eigen::MatrixXd(lambda.cwiseSqrt().asDiagonal());
  Eigen::VectorXd rhs(kNy * np + kNu * nc);
  rhs.head(kNy * np) = ydes.replicate(np, 1) - p.F * xa;
  rhs.tail(kNu * nc).setZero();
  const Eigen::VectorXd dU = Mls.colPivHouseholderQr().solve(rhs);
  const Eigen::Vector3d du_gain = g.K_y * ydes - g.K_mpc * xa;
  EXPECT_LT((du_gain - dU.head(kNu)).norm(), 1e-10);
  // Closed loop and its eigenvalues (eq. 13-14).
  EXPECT_LT((g.closed_loop - (a.A - a.B * g.K_mpc)).norm(), 1e-14);
  EXPECT_NEAR(g.spectral_radius, g.closed_loop.eigenvalues().cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT(g.spectral_radius, 1.0);
  for (int i = 0; i < g.eigenvalues.size(); ++i)
    EXPECT_LT(std::abs((g.closed_loop - g.eigenvalues[i] * Eigen::MatrixXcd::Identity(kNa, kNa)).determinant()), 1e-10);
}
