// The shipped model files against independent computations: deploy/models/qtw.yaml against the
// hand-written quad-tilt-wing of tests/support/qtw_reference (eq. 23, the vertex models OA1..OA4, the
// memberships of eq. 25-27), deploy/models/quadruple-tank.yaml against Johansson's equations
// written out here, the parameter override, copies, the digest, and evaluation without allocation.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <tuple>

#include "allocation_counter.hpp"
#include "model/model_file.hpp"
#include "model/sha256.hpp"
#include "qtw_reference.hpp"

namespace qtw = tsmpc::qtw;
using namespace tsmpc::model;

namespace {

const std::string kQtw = TSMPC_SOURCE_DIR "/deploy/models/qtw.yaml";
const std::string kTank = TSMPC_SOURCE_DIR "/deploy/models/quadruple-tank.yaml";

std::string file_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A point of the states' ranges, widened by `widen` (premises then also fall outside).
Eigen::VectorXd random_state(const Model& m, std::mt19937_64& rng, double widen = 1.0) {
  Eigen::VectorXd x(m.nx());
  for (int i = 0; i < m.nx(); ++i) {
    const auto& s = m.states()[static_cast<std::size_t>(i)];
    const double mid = 0.5 * (s.min + s.max), half = 0.5 * widen * (s.max - s.min);
    x[i] = std::uniform_real_distribution<double>(mid - half, mid + half)(rng);
  }
  return x;
}

Eigen::VectorXd random_input(int nu, std::mt19937_64& rng, double bound) {
  Eigen::VectorXd u(nu);
  for (auto& v : u) v = std::uniform_real_distribution<double>(-bound, bound)(rng);
  return u;
}

double relative(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

}  // namespace

TEST(QtwModelFile, SizesNamesUnitsAndParameters) {
  const Model m = load_model(kQtw);
  EXPECT_EQ(m.name(), "qtw");
  // The hand-written model's sizes: 6 states, 3 inputs, 3 outputs, 2 premises, 4 vertices.
  EXPECT_EQ(m.nx(), qtw::Vec6::RowsAtCompileTime);
  EXPECT_EQ(m.nu(), qtw::Vec3::RowsAtCompileTime);
  EXPECT_EQ(m.ny(), qtw::Mat36::RowsAtCompileTime);
  EXPECT_EQ(m.np(), static_cast<int>(std::tuple_size_v<decltype(qtw::Memberships{}.theta)>));
  EXPECT_EQ(m.nv(), static_cast<int>(std::tuple_size_v<qtw::Weights>));
  EXPECT_EQ(m.states()[3].name, "theta_dot");
  EXPECT_EQ(m.states()[3].unit, "rad/s");
  EXPECT_EQ(m.states()[4].min, -3.14);
  EXPECT_EQ(m.inputs()[1].name, "tau_theta");
  EXPECT_EQ(m.inputs()[1].unit, "N m");
  EXPECT_EQ(m.outputs()[2].name, "psi");
  EXPECT_EQ(m.premises()[1].name, "theta2");
  const qtw::VehicleParams v;
  EXPECT_EQ(m.parameter("Ixx"), v.Ixx);
  EXPECT_EQ(m.parameter("Iyy"), v.Iyy);
  EXPECT_EQ(m.parameter("Izz"), v.Izz);
  EXPECT_EQ(m.parameter("k"), v.k);
  EXPECT_EQ(m.parameter("l"), v.l);
  EXPECT_EQ(m.parameter("lambda_tr"), v.lambda_tr);
  EXPECT_EQ(m.source(), kQtw);
  EXPECT_EQ(m.text(), file_text(kQtw));
  EXPECT_EQ(m.sha256(), sha256_hex(file_text(kQtw)));
}

TEST(QtwModelFile, RhsEqualsTheHandWrittenEquation23) {
  const Model m = load_model(kQtw);
  const qtw::VehicleParams v;
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 1000; ++trial) {
    const Eigen::VectorXd x = random_state(m, rng, trial % 2 ? 1.0 : 3.0);
    const Eigen::VectorXd u = random_input(m.nu(), rng, 0.2);
    const qtw::Vec6 expected = qtw::attitude_rhs(v, x, u);
    EXPECT_LE(relative(m.rhs(x, u), expected), 1e-12) << "trial " << trial;
  }
}

TEST(QtwModelFile, PremisesAreThoseOfTheHandWrittenSplit) {
  const Model m = load_model(kQtw);
  std::mt19937_64 rng(12);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd x = random_state(m, rng, 2.0);
    const auto th = qtw::premises(x);
    const Eigen::VectorXd z = m.premise_values(x);
    EXPECT_EQ(z[0], th[0]);
    EXPECT_EQ(z[1], th[1]);
  }
}

TEST(QtwModelFile, VerticesAndCEqualOA1ToOA4) {
  const Model m = load_model(kQtw);
  const auto oa = qtw::vertex_models(qtw::VehicleParams{}, qtw::PremiseBounds{});
  ASSERT_EQ(m.vertices().size(), oa.size());
  for (std::size_t j = 0; j < oa.size(); ++j) {
    const auto th = qtw::vertex_premises(qtw::PremiseBounds{}, static_cast<int>(j));
    EXPECT_EQ(m.vertices()[j].z[0], th[0]) << "OA" << j + 1;
    EXPECT_EQ(m.vertices()[j].z[1], th[1]) << "OA" << j + 1;
    EXPECT_LE((m.vertices()[j].A - oa[j].A).cwiseAbs().maxCoeff(), 1e-15) << "OA" << j + 1;
    EXPECT_LE((m.vertices()[j].B - oa[j].B).cwiseAbs().maxCoeff(), 1e-15) << "OA" << j + 1;
  }
  EXPECT_TRUE(m.C() == oa[0].C) << m.C();
}

TEST(QtwModelFile, WeightsEqualTheMembershipsOfEq25To27) {
  const Model m = load_model(kQtw);
  const qtw::PremiseBounds b;
  std::mt19937_64 rng(13);
  std::array<double, 4> mu{};
  for (int trial = 0; trial < 1000; ++trial) {
    const Eigen::VectorXd x = random_state(m, rng, trial % 3 ? 1.0 : 2.5);  // a third outside
    const qtw::Memberships expected = qtw::memberships(b, x);
    const Clamped clamped = m.weights(m.premise_values(x), mu);
    for (std::size_t j = 0; j < mu.size(); ++j) EXPECT_EQ(mu[j], expected.mu[j]) << "trial " << trial;
    EXPECT_EQ(clamped[0], expected.clamped[0]);
    EXPECT_EQ(clamped[1], expected.clamped[1]);
    EXPECT_FALSE(clamped[2]);
  }
}

TEST(QtwModelFile, ParameterOverrideReDerivesEverything) {
  Model m = load_model(kQtw);
  qtw::VehicleParams v;
  v.Ixx *= 1.3;  // plant.scale.Ixx = 1.3
  m.set_parameter("Ixx", 1.3 * m.parameter("Ixx"));
  EXPECT_EQ(m.parameter("Ixx"), v.Ixx);
  std::mt19937_64 rng(14);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd x = random_state(m, rng), u = random_input(m.nu(), rng, 0.2);
    EXPECT_LE(relative(m.rhs(x, u), qtw::attitude_rhs(v, x, u)), 1e-12);
  }
  const auto oa = qtw::vertex_models(v, qtw::PremiseBounds{});
  for (std::size_t j = 0; j < oa.size(); ++j) {
    EXPECT_LE((m.vertices()[j].A - oa[j].A).cwiseAbs().maxCoeff(), 1e-15) << "OA" << j + 1;
    EXPECT_LE((m.vertices()[j].B - oa[j].B).cwiseAbs().maxCoeff(), 1e-15) << "OA" << j + 1;
  }
}

TEST(QtwModelFile, RefusedOverrideLeavesTheModelUnchanged) {
  Model m = load_model(kQtw);
  const Eigen::MatrixXd B0 = m.vertices()[0].B;
  try {
    m.set_parameter("Iyy", 0.0);  // (Izz - Ixx)/Iyy: A is not finite
    ADD_FAILURE() << "accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find(kQtw + ": with parameters.Iyy = 0: quasi_lpv.A: not finite at vertex 0"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(m.parameter("Iyy"), qtw::VehicleParams{}.Iyy);
  EXPECT_TRUE(m.vertices()[0].B == B0);
  EXPECT_THROW(m.set_parameter("Ixy", 1.0), ModelError);
  EXPECT_THROW(m.set_parameter("Ixx", std::nan("")), ModelError);
}

TEST(QtwModelFile, ACopyEvaluatesOnItsOwnStorage) {
  const Model a = load_model(kQtw);
  Model b = a;
  b.set_parameter("Izz", 2.0 * a.parameter("Izz"));
  const Eigen::VectorXd x = Eigen::VectorXd::Constant(6, 0.5), u = Eigen::VectorXd::Constant(3, 0.1);
  qtw::VehicleParams v;
  EXPECT_LE(relative(a.rhs(x, u), qtw::attitude_rhs(v, x, u)), 1e-12);
  v.Izz *= 2.0;
  EXPECT_LE(relative(b.rhs(x, u), qtw::attitude_rhs(v, x, u)), 1e-12);
  Model c = std::move(b);  // a move keeps the bytecode's slots
  EXPECT_LE(relative(c.rhs(x, u), qtw::attitude_rhs(v, x, u)), 1e-12);
}

TEST(QtwModelFile, PerStepEvaluationsAllocateNothing) {
  const Model m = load_model(kQtw);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(6, 0.2), u = Eigen::VectorXd::Constant(3, 0.01);
  Eigen::VectorXd dx(6), z(2);
  Eigen::MatrixXd A(6, 6), B(6, 3);
  std::array<double, 4> mu{};
  double sum = 0.0;
  tsmpc::test::AllocationCount count;
  for (int k = 0; k < 500; ++k) {
    x[1] = 0.004 * k - 1.0;
    m.rhs(x, u, dx);
    m.premise_values(x, z);
    m.state_matrix(z, A);
    m.input_matrix(z, B);
    sum += dx.sum() + A.sum() + B.sum() + static_cast<double>(m.weights(z, mu).count()) + mu[0];
  }
  EXPECT_EQ(count.stop(), 0);
  EXPECT_TRUE(std::isfinite(sum));
}

TEST(QuadrupleTankModelFile, RhsEqualsJohanssonsEquation1) {
  const Model m = load_model(kTank);
  EXPECT_EQ(m.nx(), 4);
  EXPECT_EQ(m.nu(), 2);
  EXPECT_EQ(m.ny(), 2);
  EXPECT_EQ(m.np(), 4);
  EXPECT_EQ(m.nv(), 16);
  const double A1 = 28, A2 = 32, A3 = 28, A4 = 32, a1 = 0.071, a2 = 0.057, a3 = 0.071, a4 = 0.057, g = 981;
  const double k1 = 3.33, k2 = 3.35, g1 = 0.7, g2 = 0.6;
  std::mt19937_64 rng(15);
  for (int trial = 0; trial < 1000; ++trial) {
    const Eigen::VectorXd h = random_state(m, rng), v = random_input(2, rng, 10.0);
    Eigen::VectorXd f(4);
    f << -a1 / A1 * std::sqrt(2 * g * h[0]) + a3 / A1 * std::sqrt(2 * g * h[2]) + g1 * k1 / A1 * v[0],
        -a2 / A2 * std::sqrt(2 * g * h[1]) + a4 / A2 * std::sqrt(2 * g * h[3]) + g2 * k2 / A2 * v[1],
        -a3 / A3 * std::sqrt(2 * g * h[2]) + (1 - g2) * k2 / A3 * v[1],
        -a4 / A4 * std::sqrt(2 * g * h[3]) + (1 - g1) * k1 / A4 * v[0];
    EXPECT_LE(relative(m.rhs(h, v), f), 1e-12) << "trial " << trial;
  }
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 1) = 0.5;
  EXPECT_TRUE(m.C() == C) << m.C();
}

TEST(QuadrupleTankModelFile, SixteenVerticesAtTheSectorsCorners) {
  const Model m = load_model(kTank);
  const double lo = 9.9045, hi = 44.2945;
  EXPECT_LT(lo, std::sqrt(2 * 981.0 / 20));
  EXPECT_GT(hi, std::sqrt(2 * 981.0 / 1));
  // Vertex 0b0110: z1, z4 at their min, z2, z3 at their max (z1 the most significant bit).
  const Vertex& v6 = m.vertices()[6];
  EXPECT_EQ(v6.z[0], lo);
  EXPECT_EQ(v6.z[1], hi);
  EXPECT_EQ(v6.z[2], hi);
  EXPECT_EQ(v6.z[3], lo);
  EXPECT_DOUBLE_EQ(v6.A(0, 0), -0.071 / 28 * lo);
  EXPECT_DOUBLE_EQ(v6.A(0, 2), 0.071 / 28 * hi);
  EXPECT_DOUBLE_EQ(v6.A(1, 1), -0.057 / 32 * hi);
  EXPECT_DOUBLE_EQ(v6.A(1, 3), 0.057 / 32 * lo);
  EXPECT_DOUBLE_EQ(v6.B(3, 0), (1 - 0.7) * 3.33 / 32);
  EXPECT_EQ(v6.A(2, 0), 0.0);
}

TEST(QuadrupleTankModelFile, WeightsBlendTheVerticesBackIntoAOfZ) {
  const Model m = load_model(kTank);
  std::mt19937_64 rng(16);
  std::array<double, 16> mu{};
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd z = m.premise_values(random_state(m, rng));
    EXPECT_TRUE(m.weights(z, mu).none());
    double sum = 0.0;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(4, 4);
    Eigen::VectorXd zb = Eigen::VectorXd::Zero(4);
    for (std::size_t j = 0; j < mu.size(); ++j) {
      EXPECT_GE(mu[j], 0.0);
      sum += mu[j];
      A += mu[j] * m.vertices()[j].A;
      zb += mu[j] * m.vertices()[j].z;
    }
    EXPECT_NEAR(sum, 1.0, 1e-14);
    EXPECT_LE((zb - z).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LE((A - m.state_matrix(z)).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(QuadrupleTankModelFile, ClampingIsReportedPerPremise) {
  const Model m = load_model(kTank);
  std::array<double, 16> mu{};
  Eigen::VectorXd z(4);
  z << 5.0, 20.0, 50.0, 30.0;  // z1 below its min, z3 above its max
  const Clamped c = m.weights(z, mu);
  EXPECT_TRUE(c[0]);
  EXPECT_FALSE(c[1]);
  EXPECT_TRUE(c[2]);
  EXPECT_FALSE(c[3]);
  double sum = 0.0;
  for (double w : mu) sum += w;
  EXPECT_NEAR(sum, 1.0, 1e-14);
  // Clamped z1 = min, z3 = max: only vertices with bit z1 = 0 and bit z3 = 1 weigh.
  for (std::size_t j = 0; j < mu.size(); ++j) {
    if ((j & 8) || !(j & 2)) {
      EXPECT_EQ(mu[j], 0.0) << j;
    }
  }
}

TEST(Sha256, KnownDigests) {
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}
