// Tests of the certificate's membership grids (tuning/membership_grid.hpp) and of its
// counterexample searches on a loop of four premises (16 vertices): the product memberships
// against the model's own weights, the grid sizes against counting, and the searches' best
// rates against brute force over vertex sequences.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <span>

#include "control/config.hpp"
#include "model/model.hpp"
#include "tuning/certify.hpp"
#include "tuning/membership_grid.hpp"

using namespace tsmpc;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace grid_test {

const std::string kTankScenario = TSMPC_SOURCE_DIR "/deploy/config/quadtank-min-phase.yaml";

double rho(const MatrixXd& M) { return M.eigenvalues().cwiseAbs().maxCoeff(); }

// A loop of 16 vertices on 3 states whose blends grow along some vertex sequences only:
// each G_ii a rotation-shear with spectral radius below 1, products of different ones above.
tuning::BlendedLoop sixteen_vertex_loop() {
  tuning::BlendedLoop loop;
  loop.premises = 4;
  std::mt19937_64 g(11);
  std::normal_distribution<double> N(0, 1);
  for (int i = 0; i < 16; ++i) {
    MatrixXd A(3, 3);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) A(r, c) = N(g);
    A *= 0.9 / rho(A);
    loop.A.push_back(A);
    loop.B.push_back(MatrixXd::Zero(3, 1));
    loop.K.push_back(MatrixXd::Zero(1, 3));
  }
  return loop;
}

// max over vertex sequences of length 1..L of rho(product)^(1/L), by enumeration.
double brute_vertex_rate(const tuning::BlendedLoop& loop, int L_max) {
  double best = 0;
  for (int L = 1; L <= L_max; ++L) {
    long codes = 1;
    for (int k = 0; k < L; ++k) codes *= 16;
    for (long code = 0; code < codes; ++code) {
      MatrixXd prod = MatrixXd::Identity(3, 3);
      long c = code;
      for (int k = 0; k < L; ++k, c /= 16) prod = loop.A[static_cast<std::size_t>(c % 16)] * prod;
      best = std::max(best, std::pow(rho(prod), 1.0 / L));
    }
  }
  return best;
}

}  // namespace grid_test

using grid_test::brute_vertex_rate;
using grid_test::kTankScenario;
using grid_test::sixteen_vertex_loop;

TEST(MembershipGrid, ProductMembershipsAreTheModelsWeightsInItsVertexOrder) {
  // The quadruple tank's 4 premises: the model's weights of its premise values are the product
  // memberships of the lower-vertex weights F0 = (max - z) / (max - min).
  const auto cfg = control::load_system_config(kTankScenario);
  const model::Model& m = *cfg.model;
  ASSERT_EQ(m.np(), 4);
  std::mt19937_64 g(5);
  for (int trial = 0; trial < 200; ++trial) {
    VectorXd z(4), w(4);
    for (int i = 0; i < 4; ++i) {
      const auto& p = m.premises()[static_cast<std::size_t>(i)];
      z[i] = std::uniform_real_distribution<double>(p.min, p.max)(g);
      w[i] = (p.max - z[i]) / (p.max - p.min);
    }
    VectorXd mu(m.nv());
    m.weights(z, std::span<double>(mu.data(), static_cast<std::size_t>(mu.size())));
    EXPECT_LT((tuning::product_memberships(w) - mu).cwiseAbs().maxCoeff(), 1e-14) << "trial " << trial;
  }
  EXPECT_LT((tuning::product_memberships(0.3, 0.8) - (VectorXd(4) << 0.24, 0.06, 0.56, 0.14).finished()).norm(), 1e-15);
}

TEST(MembershipGrid, SizesAreCountedAndCoarsenedToTheCap) {
  for (int r : {1, 2, 4, 16})
    for (int N : {1, 2, 5, 8}) {
      long n = 0;
      tuning::for_each_simplex_point(r, N, [&](const VectorXd& mu) {
        ++n;
        EXPECT_NEAR(mu.sum(), 1.0, 1e-12);
        EXPECT_GE(mu.minCoeff(), 0.0);
      });
      EXPECT_EQ(tuning::simplex_points(r, N, 1L << 40), n) << "r " << r << " N " << N;
    }
  EXPECT_EQ(tuning::simplex_points(16, 8, 1L << 40), 490314);   // C(23, 15)
  EXPECT_EQ(tuning::coarsened_simplex_grid(16, 8, 200000), 7);  // C(22, 15) = 170544
  EXPECT_EQ(tuning::coarsened_simplex_grid(4, 8, 200000), 8);   // C(11, 3) = 165: unchanged
  EXPECT_EQ(tuning::product_points(4, 21, 1L << 40), 194481);
  EXPECT_EQ(tuning::coarsened_product_grid(4, 21, 200000), 21);
  EXPECT_EQ(tuning::coarsened_product_grid(6, 21, 200000), 7);  // 7^6 = 117649, 8^6 = 262144
  const auto grid = tuning::membership_grid(4, 16, 3, 200000);
  ASSERT_EQ(grid.mu.size(), 81u);
  std::set<std::vector<double>> distinct;
  for (std::size_t k = 0; k < grid.mu.size(); ++k) {
    EXPECT_LT((grid.mu[k] - tuning::product_memberships(grid.weights[k])).norm(), 1e-15);
    distinct.insert({grid.weights[k].data(), grid.weights[k].data() + 4});
    for (int i = 0; i < 4; ++i) EXPECT_TRUE(grid.weights[k][i] == 0 || grid.weights[k][i] == 0.5 || grid.weights[k][i] == 1);
  }
  EXPECT_EQ(distinct.size(), 81u);
}

TEST(MembershipGrid, SixteenVertexSearchesMatchBruteForceOverVertexSequences) {
  const tuning::BlendedLoop loop = sixteen_vertex_loop();
  tuning::CertifySettings s;
  s.conditions = {tuning::Condition::QuadraticPairs};
  s.bisect = false;
  s.max_weight_step = {1.0, 1.0, 1.0, 1.0};  // the grid is the 16 vertices, every move allowed
  s.rate_limited_length = 3;
  const auto r = tuning::certify(loop, s);
  ASSERT_FALSE(r.certified) << r.verdict;
  // The periodic search is shortened to its cap: 2 points per premise (the vertices), length 4
  // (16^2 + 16^3 + 16^4 = 69888 sequences <= 2e6; 3 points would give 81^4).
  EXPECT_EQ(r.counterexample.periodic_points, 2);
  EXPECT_EQ(r.counterexample.longest, 4);
  EXPECT_EQ(r.counterexample.frozen_points, 21);
  EXPECT_GE(r.counterexample.best_rate, brute_vertex_rate(loop, 4) * (1 - 1e-12));
  ASSERT_TRUE(r.rate_limited_searched);
  EXPECT_EQ(r.rate_limited.longest, 3);
  EXPECT_NEAR(r.rate_limited.best_rate, brute_vertex_rate(loop, 3), 1e-9);
  for (std::size_t k = 0; k < r.counterexample.period.size(); ++k)
    EXPECT_LT((r.counterexample.period[k] - tuning::product_memberships(r.counterexample.premise_weights[k])).norm(), 1e-14);
  EXPECT_NE(tuning::certificate_text(r).find("(lower-vertex weights of z1, z2, z3, z4: "), std::string::npos)
      << tuning::certificate_text(r);

  tuning::CertifySettings wrong = s;
  wrong.max_weight_step = {0.5, 0.5};
  try {
    tuning::certify(loop, wrong);
    ADD_FAILURE() << "two steps for four premises accepted";
  } catch (const tuning::TuningError& e) {
    EXPECT_NE(std::string(e.what()).find("max_weight_step has 2 steps; the loop's memberships are products of 4 premises"),
              std::string::npos)
        << e.what();
  }
}
