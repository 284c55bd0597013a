// ZOH, augmented model, F/Phi, state prediction and unconstrained gains against direct simulation,
// on the hand-written quad-tilt-wing's vertex models (tests/support/qtw_reference.hpp).
#include <gtest/gtest.h>

#include <random>

#include "control/prediction.hpp"
#include "qtw_reference.hpp"

using namespace tsmpc::control;
namespace qtw = tsmpc::qtw;
using Eigen::VectorXd;

namespace {
constexpr int kVertices = 4;  // the quad-tilt-wing's OA1..OA4

LinearModel vertex(int j) {
  const qtw::LinearModel v = qtw::vertex_models(qtw::VehicleParams{}, qtw::PremiseBounds{})[static_cast<std::size_t>(j)];
  LinearModel m;
  m.A = v.A;
  m.B = v.B;
  m.C = v.C;
  return m;
}
// Sizes of a linear model: states, inputs, outputs, augmented states.
int nx_of(const LinearModel& m) { return static_cast<int>(m.A.rows()); }
int nu_of(const LinearModel& m) { return static_cast<int>(m.B.cols()); }
int ny_of(const LinearModel& m) { return static_cast<int>(m.C.rows()); }

// Linear ODE x_dot = A x + B u integrated by fine RK4: independent of the matrix exponential.
VectorXd rk4_linear(const LinearModel& m, VectorXd x, const VectorXd& u, double dt, int n) {
  const double h = dt / n;
  auto f = [&](const VectorXd& v) -> VectorXd { return m.A * v + m.B * u; };
  for (int i = 0; i < n; ++i) {
    const VectorXd k1 = f(x), k2 = f(x + 0.5 * h * k1), k3 = f(x + 0.5 * h * k2), k4 = f(x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}
}  // namespace

TEST(Discretize, ZohMatchesFineRk4) {
  for (int j = 0; j < kVertices; ++j) {
    const LinearModel m = vertex(j);
    const int nx = nx_of(m), nu = nu_of(m);
    const DiscreteModel d = discretize_zoh(m, 0.1);
    for (int c = 0; c < nx; ++c) {  // columns of Ad: free response from unit states
      const qtw::Vec6 e = qtw::Vec6::Unit(c);
      EXPECT_LT((d.Ad * e - rk4_linear(m, e, qtw::Vec3::Zero(), 0.1, 1000)).norm(), 1e-12);
    }
    for (int c = 0; c < nu; ++c) {  // columns of Bd: response to a held unit input from rest
      const qtw::Vec3 u = qtw::Vec3::Unit(c);
      EXPECT_LT((d.Bd * u - rk4_linear(m, qtw::Vec6::Zero(), u, 0.1, 1000)).norm(), 1e-11);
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
  const int nx = nx_of(vertex(3)), na = nx + ny_of(vertex(3));
  ASSERT_EQ(a.A.rows(), na);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0, 0.1);
  qtw::Vec6 x_prev, x;
  for (auto& v : x_prev) v = n(rng);
  qtw::Vec3 u_prev(n(rng), n(rng), n(rng));
  x = d.Ad * x_prev + d.Bd * u_prev;
  Eigen::VectorXd xa(na);
  xa << x - x_prev, d.Cd * x;
  for (int k = 0; k < 20; ++k) {
    const qtw::Vec3 u = u_prev + qtw::Vec3(n(rng), n(rng), n(rng));
    const qtw::Vec6 x_next = d.Ad * x + d.Bd * u;
    xa = a.A * xa + a.B * (u - u_prev);
    EXPECT_LT((xa.head(nx) - (x_next - x)).norm(), 1e-13);
    EXPECT_LT((a.C * xa - d.Cd * x_next).norm(), 1e-13);
    x = x_next;
    u_prev = u;
  }
}

TEST(Prediction, FAndPhiMatchMultiStepSimulation) {
  const AugmentedModel a = augment(discretize_zoh(vertex(1), 0.1));
  const int nu = nu_of(vertex(1)), ny = ny_of(vertex(1)), na = nx_of(vertex(1)) + ny;
  const int np = 29, nc = 5;
  const PredictionMatrices p = prediction_matrices(a, np, nc);
  ASSERT_EQ(p.F.rows(), ny * np);
  ASSERT_EQ(p.Phi.cols(), nu * nc);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd xa(na), dU(nu * nc);
    for (auto& v : xa) v = n(rng);
    for (auto& v : dU) v = n(rng);
    Eigen::VectorXd Y(ny * np), x = xa;
    for (int l = 0; l < np; ++l) {
      const Eigen::VectorXd du = l < nc ? Eigen::VectorXd(dU.segment(l * nu, nu)) : Eigen::VectorXd::Zero(nu);
      x = a.A * x + a.B * du;
      Y.segment(l * ny, ny) = a.C * x;
    }
    EXPECT_LT((p.F * xa + p.Phi * dU - Y).norm(), 1e-10 * (1 + Y.norm()));
  }
  EXPECT_THROW(prediction_matrices(a, 5, 5), std::invalid_argument);
}

TEST(Prediction, StatePredictionMatchesSimulation) {
  const DiscreteModel d = discretize_zoh(vertex(2), 0.1);
  const int nx = nx_of(vertex(2)), nu = nu_of(vertex(2));
  const int np = 12, nc = 4;
  const StatePrediction sp = state_prediction(d, np, nc);
  qtw::Vec6 x_prev, x;
  x_prev << 0.1, 0.2, -0.1, 0.3, 0.0, -0.2;
  x = d.Ad * x_prev + d.Bd * qtw::Vec3(0.01, 0.0, -0.01);
  Eigen::VectorXd dU(nu * nc);
  dU << 0.01, -0.02, 0.005, 0.003, 0.0, -0.01, 0.02, 0.01, 0.0, -0.004, 0.002, 0.001;
  qtw::Vec3 u(0.01, 0.0, -0.01);
  qtw::Vec6 xs = x;
  for (int l = 1; l <= np; ++l) {
    if (l - 1 < nc) u += dU.segment((l - 1) * nu, nu);
    xs = d.Ad * xs + d.Bd * u;
    qtw::Vec6 pred = x + sp.Sx.middleRows((l - 1) * nx, nx) * (x - x_prev) + sp.Su.middleRows((l - 1) * nx, nx) * dU;
    EXPECT_LT((pred - xs).norm(), 1e-12) << "l=" << l;
  }
}

TEST(Gains, UnconstrainedLawMatchesBatchLeastSquares) {
  const AugmentedModel a = augment(discretize_zoh(vertex(0), 0.1));
  const int nu = nu_of(vertex(0)), ny = ny_of(vertex(0)), na = nx_of(vertex(0)) + ny;
  const int np = 29, nc = 5;
  const PredictionMatrices p = prediction_matrices(a, np, nc);
  const Eigen::VectorXd lambda = Eigen::VectorXd::Constant(nu * nc, 0.3);
  const UnconstrainedGains g = unconstrained_gains(a, p, lambda);
  Eigen::VectorXd xa(na);
  xa << 0.01, 0.02, -0.01, 0.0, 0.03, 0.01, 0.2, -0.1, 0.4;
  const Eigen::Vector3d ydes(0.6, 0.5, 1.0);
  // Independent: minimise |Rs - F xa - Phi dU|^2 + dU' R dU as a stacked least-squares problem.
  Eigen::MatrixXd Mls(ny * np + nu * nc, nu * nc);
  Mls << p.Phi, Eigen::MatrixXd(lambda.cwiseSqrt().asDiagonal());
  Eigen::VectorXd rhs(ny * np + nu * nc);
  rhs.head(ny * np) = ydes.replicate(np, 1) - p.F * xa;
  rhs.tail(nu * nc).setZero();
  const Eigen::VectorXd dU = Mls.colPivHouseholderQr().solve(rhs);
  const Eigen::Vector3d du_gain = g.K_y * ydes - g.K_mpc * xa;
  EXPECT_LT((du_gain - dU.head(nu)).norm(), 1e-10);
  // Closed loop and its eigenvalues (eq. 13-14).
  EXPECT_LT((g.closed_loop - (a.A - a.B * g.K_mpc)).norm(), 1e-14);
  EXPECT_NEAR(g.spectral_radius, g.closed_loop.eigenvalues().cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT(g.spectral_radius, 1.0);
  for (int i = 0; i < g.eigenvalues.size(); ++i)
    EXPECT_LT(std::abs((g.closed_loop - g.eigenvalues[i] * Eigen::MatrixXcd::Identity(na, na)).determinant()), 1e-10);
}
