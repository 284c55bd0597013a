// The plant, the T-S split and the memberships against independent computations: the hand-written
// quad-tilt-wing (tests/support/qtw_reference.hpp) against itself and the model file's CVODE plant.
#include <gtest/gtest.h>

#include <random>

#include "control/plant.hpp"
#include "control/ts_model.hpp"
#include "default_config.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
namespace qtw = tsmpc::qtw;

namespace {
qtw::Vec6 random_state(std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> d(-scale, scale);
  qtw::Vec6 x;
  for (auto& v : x) v = d(rng);
  return x;
}
}  // namespace

TEST(TsModel, ExactForRandomStatesAndInputs) {
  const qtw::VehicleParams p;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> du(-0.2, 0.2);
  for (int trial = 0; trial < 1000; ++trial) {
    // Also outside the premise region: the quasi-LPV form is exact everywhere.
    const qtw::Vec6 x = random_state(rng, trial % 2 ? 0.9 : 3.0);
    const qtw::Vec3 u(du(rng), du(rng), du(rng));
    const auto th = qtw::premises(x);
    const qtw::LinearModel m = qtw::lpv_model(p, th[0], th[1]);
    const qtw::Vec6 lpv = m.A * x + m.B * u;
    const qtw::Vec6 nl = qtw::attitude_rhs(p, x, u);
    EXPECT_LT((lpv - nl).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + nl.cwiseAbs().maxCoeff()));
  }
}

TEST(TsModel, RhsMatchesEquation23Literally) {
  const qtw::VehicleParams p;
  const qtw::Vec6 x(0.1, 0.3, -0.2, 0.4, 0.5, -0.7);
  const qtw::Vec3 u(0.01, -0.02, 0.03);
  const qtw::Vec6 f = qtw::attitude_rhs(p, x, u);
  EXPECT_DOUBLE_EQ(f[1], u[0] / p.Ixx + (p.Iyy - p.Izz) / p.Ixx * x[3] * x[5]);
  EXPECT_DOUBLE_EQ(f[3], u[1] / p.Iyy + (p.Izz - p.Ixx) / p.Iyy * x[1] * x[5]);
  EXPECT_DOUBLE_EQ(f[5], u[2] / p.Izz + (p.Ixx - p.Iyy) / p.Izz * x[1] * x[3]);
  EXPECT_EQ(f[0], x[1]);
  EXPECT_EQ(f[2], x[3]);
  EXPECT_EQ(f[4], x[5]);
}

TEST(TsModel, MembershipsConvexAndReconstructPremises) {
  const qtw::PremiseBounds b;
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 500; ++trial) {
    const qtw::Vec6 x = random_state(rng, 0.99);
    const qtw::Memberships m = qtw::memberships(b, x);
    double sum = 0;
    for (double w : m.mu) {
      EXPECT_GE(w, 0.0);
      EXPECT_LE(w, 1.0);
      sum += w;
    }
    EXPECT_NEAR(sum, 1.0, 1e-15);
    EXPECT_FALSE(m.outside());
    // eq. (25)-(26): theta_p = F0 lo + F1 hi, i.e. the weighted vertices reproduce the premises,
    // and the weighted vertex models reproduce A(theta).
    double th1 = 0, th2 = 0;
    qtw::Mat6 A = qtw::Mat6::Zero();
    const auto verts = qtw::vertex_models(qtw::VehicleParams{}, b);
    for (int j = 0; j < static_cast<int>(verts.size()); ++j) {
      const auto v = qtw::vertex_premises(b, j);
      th1 += m.mu[j] * v[0];
      th2 += m.mu[j] * v[1];
      A += m.mu[j] * verts[j].A;
    }
    EXPECT_NEAR(th1, x[1], 1e-14);
    EXPECT_NEAR(th2, x[5], 1e-14);
    EXPECT_LT((A - qtw::lpv_state_matrix(qtw::VehicleParams{}, x[1], x[5])).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(TsModel, VertexOrderAndClampingReported) {
  const qtw::PremiseBounds b;
  qtw::Vec6 x = qtw::Vec6::Zero();
  x[1] = -1.0;  // theta1 at lo
  x[5] = 1.0;   // theta2 at hi -> OA2
  qtw::Memberships m = qtw::memberships(b, x);
  EXPECT_DOUBLE_EQ(m.mu[1], 1.0);
  x[1] = 2.5;  // beyond hi: clamped to hi, reported
  x[5] = -4.0;
  m = qtw::memberships(b, x);
  EXPECT_TRUE(m.clamped[0]);
  EXPECT_TRUE(m.clamped[1]);
  EXPECT_TRUE(m.outside());
  EXPECT_DOUBLE_EQ(m.mu[2], 1.0);  // (hi, lo) = OA3
  EXPECT_DOUBLE_EQ(m.theta[0], 2.5);  // the measured value is kept
}

// The loop's membership map (the model file's premises and sectors) at the same points: the same
// vertex order and clamping as the hand-written eq. (25)-(27).
TEST(TsModel, MembershipMapOrdersAndClampsLikeTheHandWrittenSplit) {
  const MembershipMap map(tsmpc::test::qtw_model());
  StateVec x = StateVec::Zero(6);
  x[1] = -1.0;
  x[5] = 1.0;
  Memberships m = map(x);
  ASSERT_EQ(m.mu.size(), 4);
  ASSERT_EQ(m.theta.size(), 2);
  EXPECT_DOUBLE_EQ(m.mu[1], 1.0);
  EXPECT_FALSE(m.outside());
  x[1] = 2.5;
  x[5] = -4.0;
  m = map(x);
  EXPECT_TRUE(m.clamped[0]);
  EXPECT_TRUE(m.clamped[1]);
  EXPECT_EQ(m.clamped.count(), 2u);
  EXPECT_TRUE(m.outside());
  EXPECT_DOUBLE_EQ(m.mu[2], 1.0);
  EXPECT_DOUBLE_EQ(m.theta[0], 2.5);
  EXPECT_DOUBLE_EQ(m.theta[1], -4.0);
}

TEST(Plant, CvodeMatchesFineRk4) {
  const qtw::VehicleParams p;  // the hand-written model's constants (eq. 23), the RK4 oracle's
  CvodePlant plant(tsmpc::test::qtw_model());
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> du(-0.1, 0.1);
  StateVec xc = StateVec::Zero(6);
  qtw::Vec6 xr;
  xc << 0.1, 0.5, -0.2, 0.8, 0.3, -0.6;
  xr = xc;
  for (int k = 0; k < 50; ++k) {
    const qtw::Vec3 u(du(rng), du(rng), 0.5 * du(rng));
    xc = plant.advance(xc, u, 0.1);
    xr = qtw::rk4_advance(p, xr, u, 0.1, 2000);
  }
  ASSERT_EQ(xc.size(), 6);
  EXPECT_LT((xc - xr).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(Plant, RejectsNonFinite) {
  CvodePlant plant(tsmpc::test::qtw_model());
  StateVec x = StateVec::Zero(6);
  x[2] = std::nan("");
  EXPECT_THROW(plant.advance(x, InputVec::Zero(3), 0.1), std::invalid_argument);
}

TEST(Plant, RejectsSizesThatAreNotTheModels) {
  CvodePlant plant(tsmpc::test::qtw_model());
  EXPECT_THROW(plant.advance(StateVec::Zero(5), InputVec::Zero(3), 0.1), std::invalid_argument);
  EXPECT_THROW(plant.advance(StateVec::Zero(6), InputVec::Zero(2), 0.1), std::invalid_argument);
  EXPECT_NO_THROW(plant.advance(StateVec::Zero(6), InputVec::Zero(3), 0.1));
}

TEST(Vehicle, MixerReproducesTorques) {
  const qtw::VehicleParams p;
  const qtw::Vec3 u(0.05, -0.03, 0.01);
  const Eigen::Vector4d w2 = qtw::rotor_speeds_squared(p, u);
  const double kl = p.k * p.l, kt = p.k * p.lambda_tr;
  EXPECT_NEAR(kl * (w2[0] - w2[1] + w2[2] - w2[3]), u[0], 1e-12);
  EXPECT_NEAR(kl * (w2[0] + w2[1] - w2[2] - w2[3]), u[1], 1e-12);
  EXPECT_NEAR(kt * (w2[0] - w2[1] - w2[2] + w2[3]), u[2], 1e-12);
}
