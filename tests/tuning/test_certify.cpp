// Tests of the stability certificate of the blended loop (tuning/certify.hpp): closed forms on
// scalar loops, the vehicle's spectral radii, and checks of every certificate that do not use the
// LMIs (V along random and adversarial membership sequences, eigenvalues of G' P G - a^2 P), and
// of every counterexample (simulation of the periodic sequence).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>

#include "../control/default_config.hpp"
#include "control/config.hpp"
#include "control/prediction.hpp"
#include "tuning/analytical.hpp"
#include "tuning/certify.hpp"
#include "tuning/pso.hpp"
#include "tuning/report.hpp"

using namespace tsmpc;
using tsmpc::test::default_config;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using tuning::Condition;

namespace {

double rho(const MatrixXd& M) { return M.eigenvalues().cwiseAbs().maxCoeff(); }
double eig_max(const MatrixXd& S) {
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(0.5 * (S + S.transpose())).eigenvalues().maxCoeff();
}

/// G_ij = A_i - B_i K_j assembled here from the tuner's region models and the core's gains.
std::vector<std::vector<MatrixXd>> pairs_of(const control::SystemConfig& cfg, const control::TuningSet& t) {
  std::vector<MatrixXd> A, B, K;
  for (int j = 0; j < 4; ++j) {
    const auto a = tuning::region_model(cfg, j + 1);
    const auto& r = t.regions[static_cast<std::size_t>(j)];
    A.push_back(a.A);
    B.push_back(a.B);
    K.push_back(control::unconstrained_gains(a, control::prediction_matrices(a, r.np, r.nc), r.lambda).K_mpc);
  }
  std::vector<std::vector<MatrixXd>> G(4);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) G[i].push_back(A[i] - B[i] * K[j]);
  return G;
}

/// x+ = sum_ij mu_i mu_j G_ij x, written out here (not BlendedLoop::blend).
MatrixXd blend(const std::vector<std::vector<MatrixXd>>& G, const VectorXd& mu) {
  MatrixXd S = MatrixXd::Zero(G[0][0].rows(), G[0][0].cols());
  for (std::size_t i = 0; i < G.size(); ++i)
    for (std::size_t j = 0; j < G.size(); ++j) S += mu[static_cast<Eigen::Index>(i)] * mu[static_cast<Eigen::Index>(j)] * G[i][j];
  return S;
}

MatrixXd p_of(const std::vector<MatrixXd>& P, const VectorXd& mu) {
  if (P.size() == 1) return P[0];
  MatrixXd S = MatrixXd::Zero(P[0].rows(), P[0].cols());
  for (std::size_t k = 0; k < P.size(); ++k) S += mu[static_cast<Eigen::Index>(k)] * P[k];
  return S;
}

double V(const std::vector<MatrixXd>& P, const VectorXd& mu, const VectorXd& x) { return x.dot(p_of(P, mu) * x); }

VectorXd random_product(std::mt19937_64& g) {
  std::uniform_real_distribution<double> U(0, 1);
  return tuning::product_memberships(U(g), U(g));
}

VectorXd random_simplex(std::mt19937_64& g, int r = 4) {  // Dirichlet(1)
  std::exponential_distribution<double> E(1.0);
  VectorXd mu(r);
  for (int i = 0; i < r; ++i) mu[i] = E(g);
  return mu / mu.sum();
}

VectorXd random_state(std::mt19937_64& g, int n = 9) {
  std::normal_distribution<double> N;
  VectorXd x(n);
  for (int i = 0; i < n; ++i) x[i] = N(g);
  return x;
}

/// Memberships an adversary picks from: the product set on an 11 x 11 grid and the simplex with
/// coordinates k/6 (which contains the pairs and vertices).
std::vector<VectorXd> adversary_set() {
  std::vector<VectorXd> out;
  for (int p = 0; p <= 10; ++p)
    for (int q = 0; q <= 10; ++q) out.push_back(tuning::product_memberships(p / 10.0, q / 10.0));
  for (int a = 0; a <= 6; ++a)
    for (int b = 0; a + b <= 6; ++b)
      for (int c = 0; a + b + c <= 6; ++c) out.push_back((VectorXd(4) << a, b, c, 6 - a - b - c).finished() / 6.0);
  return out;
}

/// Largest V(k+1)/V(k) met along random and greedy-adversarial sequences of the blended loop.
/// Adversary: at every step it picks, over adversary_set(), mu(k+1) (and, for one P, the mu(k) of
/// the step) maximising V(k+1)/V(k).
double worst_ratio(const std::vector<std::vector<MatrixXd>>& G, const std::vector<MatrixXd>& P, std::uint64_t seed,
                   int random_runs, int greedy_runs, int steps) {
  std::mt19937_64 g(seed);
  double worst = 0;
  for (int run = 0; run < random_runs; ++run) {
    VectorXd x = random_state(g);
    VectorXd mu = run % 2 ? random_simplex(g) : random_product(g);
    for (int k = 0; k < steps; ++k) {
      const VectorXd mu_next = run % 2 ? random_simplex(g) : random_product(g);
      const VectorXd xn = blend(G, mu) * x;
      worst = std::max(worst, V(P, mu_next, xn) / V(P, mu, x));
      x = xn / xn.norm();
      mu = mu_next;
    }
  }
  const auto set = adversary_set();
  std::vector<MatrixXd> Gs;
  for (const auto& m : set) Gs.push_back(blend(G, m));
  for (int run = 0; run < greedy_runs; ++run) {
    VectorXd x = random_state(g);
    std::size_t cur = 0;  // index of mu(k)
    for (int k = 0; k < steps; ++k) {
      double best = -1;
      std::size_t bi = 0, bj = 0;
      for (std::size_t i = 0; i < set.size(); ++i) {
        if (P.size() > 1 && i != cur) continue;  // with P(mu), mu(k) is already fixed by V(k)
        const VectorXd xn = Gs[i] * x;
        const double v0 = V(P, set[i], x);
        for (std::size_t j = 0; j < set.size(); ++j) {
          const double q = V(P, set[j], xn) / v0;
          if (q > best) {
            best = q;
            bi = i;
            bj = j;
          }
          if (P.size() == 1) break;  // V(k+1) does not depend on mu(k+1)
        }
      }
      worst = std::max(worst, best);
      const VectorXd xn = Gs[bi] * x;
      x = xn / xn.norm();
      cur = P.size() > 1 ? bj : bi;
    }
  }
  return worst;
}

const control::TuningSet& analytical_tuning() {
  static const control::TuningSet t = tuning::tune_analytical(default_config()).tuning;
  return t;
}

/// The analytical tuning's quadratic certificates (pairs, Tanaka-Wang), computed once.
const tuning::CertifyResult& analytical_quadratic() {
  static const tuning::CertifyResult r = [] {
    tuning::CertifySettings s;
    s.conditions = {Condition::QuadraticPairs, Condition::QuadraticTanakaWang};
    s.alpha_tolerance = 1e-3;
    return tuning::certify(tuning::blended_loop(default_config(), analytical_tuning()), s);
  }();
  return r;
}

}  // namespace

// ---------------------------------------------------------------- closed forms
TEST(Certify, ScalarLoopsMatchClosedFormsOfEveryQuadraticCondition) {
  // n = 1, r = 4, and B_i = e_i', K_j(i) = a_i - g_ij so that G_ij = g_ij is free. With one state
  // P is a positive scalar and cancels:
  //   pairs:       a* = max |g_ij|
  //   Tanaka-Wang: a* = max(|g_ii|, |g_ij + g_ji| / 2)
  //   Tuan:        a* = max(|g_ii|, |(2/3) g_ii + g_ij + g_ji| / (8/3))  (2x2 blocks [[c a^2, s], [s, c]])
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> U(-1.25, 1.25);
  int held[3] = {0, 0, 0}, failed[3] = {0, 0, 0};
  for (int trial = 0; trial < 12; ++trial) {
    MatrixXd g(4, 4);
    for (int i = 0; i < 16; ++i) g.data()[i] = (0.5 + 0.15 * trial) * U(gen);  // from benign to hopeless
    for (int i = 0; i < 4; ++i) g(i, i) = 0.7 * U(gen);                         // stable diagonal
    tuning::BlendedLoop loop;
    for (int i = 0; i < 4; ++i) {
      loop.A.push_back(MatrixXd::Constant(1, 1, 0.3 * i));
      MatrixXd B = MatrixXd::Zero(1, 4);
      B(0, i) = 1;
      loop.B.push_back(B);
    }
    for (int j = 0; j < 4; ++j) {
      MatrixXd K(4, 1);
      for (int i = 0; i < 4; ++i) K(i, 0) = 0.3 * i - g(i, j);
      loop.K.push_back(K);
    }
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) ASSERT_NEAR(loop.G(i, j)(0, 0), g(i, j), 1e-15);
    double a_pairs = g.cwiseAbs().maxCoeff(), a_tw = 0, a_tuan = 0;
    for (int i = 0; i < 4; ++i) {
      a_tw = std::max(a_tw, std::abs(g(i, i)));
      a_tuan = std::max(a_tuan, std::abs(g(i, i)));
      for (int j = 0; j < 4; ++j) {
        if (i == j) continue;
        a_tw = std::max(a_tw, std::abs(g(i, j) + g(j, i)) / 2);
        a_tuan = std::max(a_tuan, std::abs(2.0 / 3 * g(i, i) + g(i, j) + g(j, i)) / (8.0 / 3));
      }
    }
    tuning::CertifySettings s;
    s.alpha_tolerance = 1e-5;
    s.conditions = {Condition::QuadraticPairs, Condition::QuadraticTanakaWang, Condition::QuadraticTuan};
    const auto r = tuning::certify(loop, s);
    ASSERT_EQ(r.conditions.size(), 3u);
    const double oracle[3] = {a_pairs, a_tw, a_tuan};
    for (int c = 0; c < 3; ++c) {
      const auto& cr = r.conditions[static_cast<std::size_t>(c)];
      SCOPED_TRACE("trial " + std::to_string(trial) + ", " + tuning::to_string(cr.condition));
      if (oracle[c] < 1 - 1e-3) {
        ++held[c];
        ASSERT_TRUE(cr.holds) << cr.note;
        EXPECT_GE(cr.alpha, oracle[c] - 1e-6);
        EXPECT_LE(cr.alpha, oracle[c] + 2 * s.alpha_tolerance);
      } else if (oracle[c] > 1 + 1e-3) {
        ++failed[c];
        EXPECT_FALSE(cr.holds);
      }
    }
    EXPECT_LE(a_tuan, a_tw + 1e-12);  // Tuan's relaxation is never more conservative
  }
  for (int c = 0; c < 3; ++c) {  // the trials exercise both outcomes of every condition
    EXPECT_GT(held[c], 0) << c;
    EXPECT_GT(failed[c], 0) << c;
  }
}

TEST(Certify, MembershipDependentIsNoMoreConservativeThanTuanOnScalarLoops) {
  tuning::BlendedLoop loop;
  const double g[2][2] = {{0.6, 1.3}, {-0.5, -0.8}};
  for (int i = 0; i < 2; ++i) {
    loop.A.push_back(MatrixXd::Constant(1, 1, 0.0));
    MatrixXd B = MatrixXd::Zero(1, 2);
    B(0, i) = 1;
    loop.B.push_back(B);
  }
  for (int j = 0; j < 2; ++j) loop.K.push_back((MatrixXd(2, 1) << -g[0][j], -g[1][j]).finished());
  tuning::CertifySettings s;
  s.conditions = {Condition::QuadraticTuan, Condition::MembershipDependent};
  s.alpha_tolerance = 1e-5;
  const auto r = tuning::certify(loop, s);
  ASSERT_TRUE(r.conditions[0].holds);
  ASSERT_TRUE(r.conditions[1].holds);
  // r = 2: Tuan a* = max(|g_ii|, |2 g_ii + g_12 + g_21| / 4) = max(0.8, 1.0/4, 0.8/4) = 0.8
  EXPECT_NEAR(r.conditions[0].alpha, 0.8, 2e-5);
  EXPECT_LE(r.conditions[1].alpha, r.conditions[0].alpha + 2e-5);
  EXPECT_EQ(r.conditions[1].P.size(), 2u);
}

TEST(Certify, ProductMembershipsAreTheControllersMemberships) {
  // The counterexample search stays in the set the estimator can produce: control::memberships
  // of a state with premises (phi_dot, psi_dot), F0 = (hi - theta) / (hi - lo).
  const auto cfg = default_config();
  const control::MembershipMap memberships(*cfg.model);
  std::mt19937_64 g(9);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int k = 0; k < 50; ++k) {
    control::StateVec x = control::StateVec::Zero(cfg.model->nx());
    x[1] = U(g);  // phi_dot = theta1
    x[5] = U(g);  // psi_dot = theta2
    const auto m = memberships(x);
    const auto& z = cfg.model->premises();
    const double a = (z[0].max - x[1]) / (z[0].max - z[0].min);
    const double b = (z[1].max - x[5]) / (z[1].max - z[1].min);
    const VectorXd mu = tuning::product_memberships(a, b);
    ASSERT_EQ(m.mu.size(), 4);
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(mu[i], m.mu[i], 1e-12);
  }
}

TEST(Certify, GainsUseTheQpOutputWeight) {
  // The QP minimises q |Y - R|^2 + dU' Rbar dU: its unconstrained first move is the first rows of
  // (q Phi'Phi + Rbar)^-1 q Phi'F, written here without dividing lambda by q.
  auto cfg = default_config();
  cfg.output_weight = 3.0;
  const auto& t = analytical_tuning();
  const auto loop = tuning::blended_loop(cfg, t);
  for (int j = 0; j < 4; ++j) {
    const auto a = tuning::region_model(cfg, j + 1);
    const auto& r = t.regions[static_cast<std::size_t>(j)];
    const auto p = control::prediction_matrices(a, r.np, r.nc);
    const MatrixXd H = 3.0 * p.Phi.transpose() * p.Phi + MatrixXd(r.lambda.asDiagonal());
    const MatrixXd K = H.ldlt().solve(3.0 * p.Phi.transpose() * p.F).topRows(3);
    EXPECT_LT((loop.K[static_cast<std::size_t>(j)] - K).norm(), 1e-9 * K.norm()) << j;
  }
}

// ---------------------------------------------------------------- the vehicle
TEST(Certify, ReproducesTheSpectralRadiiOfTheAnalyticalTuning) {
  const auto cfg = default_config();
  const auto G = pairs_of(cfg, analytical_tuning());
  double local = 0, pairs = 0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) (i == j ? local : pairs) = std::max(i == j ? local : pairs, rho(G[i][j]));
  EXPECT_NEAR(local, 0.978, 1e-3);   // local loops 0.978 (docs/reproduction.md)
  EXPECT_NEAR(pairs, 1.0145, 5e-4);  // largest pair 1.0145 (docs/reproduction.md)
  const auto& r = analytical_quadratic();
  EXPECT_NEAR(r.max_rho_local, local, 1e-12);
  EXPECT_NEAR(r.max_rho_pairs, std::max(local, pairs), 1e-12);
  // the pair condition cannot hold with a pair outside the unit circle, and does not
  EXPECT_FALSE(r.conditions[0].holds);
  EXPECT_NE(r.conditions[0].note.find("cannot hold"), std::string::npos);
}

TEST(Certify, ReferenceIsACommonEquilibriumSoTheErrorFollowsTheBlendedLoop) {
  // Du_j = K_y,j y_des - K_j x: x* = [0; y_des] is a fixed point of every pair with its reference
  // term, so e = x - x* obeys e+ = G(mu) e for any memberships and a constant y_des (docs/tuning.md).
  const auto cfg = default_config();
  const auto& t = analytical_tuning();
  VectorXd xs = VectorXd::Zero(9);
  xs.tail(3) << 0.6, 0.5, 1.0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const auto ai = tuning::region_model(cfg, i + 1), aj = tuning::region_model(cfg, j + 1);
      const auto& r = t.regions[static_cast<std::size_t>(j)];
      const auto g = control::unconstrained_gains(aj, control::prediction_matrices(aj, r.np, r.nc), r.lambda);
      const VectorXd next = (ai.A - ai.B * g.K_mpc) * xs + ai.B * g.K_y * xs.tail(3);
      EXPECT_LT((next - xs).norm(), 1e-9 * xs.norm()) << i << j;
    }
}

TEST(Certify, AnalyticalTuningCertificateSurvivesRandomAndAdversarialMemberships) {
  const auto& r = analytical_quadratic();
  ASSERT_TRUE(r.certified) << r.verdict;
  const auto& tw = r.conditions[1];
  ASSERT_EQ(tw.condition, Condition::QuadraticTanakaWang);
  ASSERT_TRUE(tw.holds);
  const auto G = pairs_of(default_config(), analytical_tuning());
  // V strictly decreases (certificate at a = 1) ...
  const double w1 = worst_ratio(G, tw.P, 1, 200, 12, 60);
  EXPECT_LT(w1, 1.0);
  // ... and by at least a^2 with the certificate of the best decay rate.
  const double wa = worst_ratio(G, tw.P_alpha, 2, 100, 8, 60);
  EXPECT_LE(wa, tw.alpha * tw.alpha * (1 + 1e-7));
  // The check has teeth: the Euclidean norm (P = I) is not a Lyapunov function of this loop.
  EXPECT_GT(worst_ratio(G, {MatrixXd::Identity(9, 9)}, 3, 0, 4, 30), 1.0);
}

TEST(Certify, TanakaWangCertificateFromFirstPrinciples) {
  // The conditions of Tanaka, Ikeda & Wang (1998) written without Schur complements, in the
  // original coordinates: G_ii' P G_ii - a^2 P < 0 and H_ij' P H_ij - a^2 P <= 0, H = (G_ij + G_ji)/2.
  const auto& tw = analytical_quadratic().conditions[1];
  ASSERT_TRUE(tw.holds);
  const auto G = pairs_of(default_config(), analytical_tuning());
  for (int pass = 0; pass < 2; ++pass) {
    const MatrixXd& P = pass == 0 ? tw.P[0] : tw.P_alpha[0];
    const double a2 = pass == 0 ? 1.0 : tw.alpha * tw.alpha;
    const Eigen::SelfAdjointEigenSolver<MatrixXd> es(P);
    ASSERT_GT(es.eigenvalues().minCoeff(), 0.0);
    if (pass == 0) {
      EXPECT_NEAR(es.eigenvalues().maxCoeff() / es.eigenvalues().minCoeff(), tw.cond_p, 1e-6 * tw.cond_p);
    }
    const double scale = es.eigenvalues().maxCoeff();
    for (int i = 0; i < 4; ++i)
      for (int j = i; j < 4; ++j) {
        const MatrixXd H = 0.5 * (G[i][j] + G[j][i]);
        EXPECT_LT(eig_max(H.transpose() * P * H - a2 * P), (pass == 0 ? 0.0 : 1e-9 * scale)) << i << j;
      }
  }
  // The pair (i, j) with rho(G_ij) > 1 grows in every norm: no P could satisfy the pair condition.
  const auto& r = analytical_quadratic();
  const MatrixXd& Gw = G[r.worst_pair_i][r.worst_pair_j];
  EXPECT_GT(rho(Gw), 1.0);
  EXPECT_GT(eig_max(Gw.transpose() * tw.P[0] * Gw - tw.P[0]), 0.0);
}

TEST(Certify, MembershipDependentCertificateOnTheVehicle) {
  // V = x' P(mu(k)) x: the claim is V(k+1) < V(k) for every x, mu(k), mu(k+1) in the simplex.
  tuning::CertifySettings s;
  s.conditions = {Condition::MembershipDependent};
  s.bisect = false;
  const auto r = tuning::certify(tuning::blended_loop(default_config(), analytical_tuning()), s);
  ASSERT_EQ(r.conditions.size(), 1u);
  const auto& c = r.conditions[0];
  ASSERT_TRUE(c.holds) << c.note;
  ASSERT_EQ(c.P.size(), 4u);
  EXPECT_TRUE(std::isnan(c.alpha) || c.alpha <= 1.0);
  const auto G = pairs_of(default_config(), analytical_tuning());
  std::mt19937_64 g(7);
  double worst = 0;
  for (int k = 0; k < 3000; ++k) {
    const VectorXd mu = random_simplex(g), mun = random_simplex(g), x = random_state(g);
    worst = std::max(worst, V(c.P, mun, blend(G, mu) * x) / V(c.P, mu, x));
  }
  EXPECT_LT(worst, 1.0);
  EXPECT_LT(worst_ratio(G, c.P, 8, 60, 6, 40), 1.0);
}

TEST(Certify, UncertifiedPsoTuningHasACounterexampleThatGrowsInSimulation) {
  const auto cfg = default_config();
  tuning::PsoSettings ps;
  ps.population = 6;
  ps.iterations = 4;
  ps.seed = 42;
  ps.threads = 2;
  const auto pso = tuning::run_pso(cfg, ps);
  tuning::CertifySettings s;
  s.bisect = false;
  const auto r = tuning::certify(tuning::blended_loop(cfg, pso.tuning), s);
  ASSERT_FALSE(r.certified) << r.verdict;
  for (const auto& c : r.conditions) EXPECT_FALSE(c.holds) << tuning::to_string(c.condition);
  if (!r.counterexample.found) {
    EXPECT_EQ(r.verdict, "not certified (the conditions are only sufficient)");
    return;
  }
  const auto& ce = r.counterexample;
  EXPECT_GT(ce.growth_rate, 1.0);
  EXPECT_NE(r.verdict.find("counterexample"), std::string::npos);
  // memberships the premises can produce
  for (std::size_t k = 0; k < ce.period.size(); ++k) {
    const auto& ab = ce.premise_weights[k];
    EXPECT_LT((ce.period[k] - tuning::product_memberships(ab[0], ab[1])).norm(), 1e-12);
  }
  // simulate the periodic sequence of the linear blended loop from a random state
  const auto G = pairs_of(cfg, pso.tuning);
  std::mt19937_64 g(3);
  VectorXd x = random_state(g);
  const int L = static_cast<int>(ce.period.size()), periods = 60;
  double log_growth = 0;
  for (int k = 0; k < L * periods; ++k) {
    x = blend(G, ce.period[static_cast<std::size_t>(k % L)]) * x;
    log_growth += std::log(x.norm());
    x /= x.norm();
  }
  const double rate = std::exp(log_growth / (L * periods));
  EXPECT_GT(rate, 1.0);
  EXPECT_NEAR(rate, ce.growth_rate, 0.03 * ce.growth_rate);

  // Rate-limited search: with whole-range steps its grid is the four vertices and every vertex
  // sequence is allowed, so its best rate is the brute-force maximum over vertex sequences of
  // length <= 4 computed here; with small steps its best period respects them and its rate is
  // what simulation gives.
  tuning::CertifySettings q = s;
  q.conditions = {Condition::QuadraticPairs};
  q.max_weight_step = {1.0, 1.0};
  q.rate_limited_length = 4;
  const auto wide = tuning::certify(tuning::blended_loop(cfg, pso.tuning), q);
  ASSERT_TRUE(wide.rate_limited_searched);
  double brute = 0;
  for (int L = 1; L <= 4; ++L)
    for (int code = 0; code < (1 << (2 * L)); ++code) {
      MatrixXd prod = MatrixXd::Identity(9, 9);
      for (int k = 0; k < L; ++k) prod = G[(code >> (2 * k)) & 3][(code >> (2 * k)) & 3] * prod;
      brute = std::max(brute, std::pow(rho(prod), 1.0 / L));
    }
  EXPECT_NEAR(wide.rate_limited.best_rate, brute, 1e-9 * brute);
  q.max_weight_step = {0.25, 0.125};
  q.rate_limited_length = 4;
  const auto slow = tuning::certify(tuning::blended_loop(cfg, pso.tuning), q);
  const auto& rl = slow.rate_limited;
  ASSERT_FALSE(rl.period.empty());
  const int Lr = static_cast<int>(rl.period.size());
  for (int k = 0; k < Lr; ++k) {
    const auto& u = rl.premise_weights[static_cast<std::size_t>(k)];
    const auto& v = rl.premise_weights[static_cast<std::size_t>((k + 1) % Lr)];
    EXPECT_LE(std::abs(u[0] - v[0]), 0.25 + 1e-12);
    EXPECT_LE(std::abs(u[1] - v[1]), 0.125 + 1e-12);
  }
  x = random_state(g);
  log_growth = 0;
  for (int k = 0; k < Lr * periods; ++k) {
    x = blend(G, rl.period[static_cast<std::size_t>(k % Lr)]) * x;
    log_growth += std::log(x.norm());
    x /= x.norm();
  }
  EXPECT_NEAR(std::exp(log_growth / (Lr * periods)), rl.best_rate, 0.03 * rl.best_rate);
  EXPECT_EQ(rl.found, rl.best_rate > 1.0 + 1e-9);
}

TEST(Certify, ScalingChangesNeitherTheVerdictNorTheDecayRate) {
  tuning::CertifySettings s;
  s.conditions = {Condition::QuadraticTanakaWang};
  s.alpha_tolerance = 2e-3;
  const auto loop = tuning::blended_loop(default_config(), analytical_tuning());
  const auto a = tuning::certify(loop, s);
  s.scale_states = false;
  const auto b = tuning::certify(loop, s);
  EXPECT_TRUE(b.scaling.isOnes());
  ASSERT_EQ(a.conditions[0].holds, b.conditions[0].holds);
  if (a.conditions[0].holds) {
    EXPECT_NEAR(a.conditions[0].alpha, b.conditions[0].alpha, 2 * s.alpha_tolerance);
  }
}

TEST(Certify, BalancingUndoesABadlyScaledState) {
  // A loop expressed in states scaled by T = diag(2^10, 1, 2^-10): balancing must find D ~ T.
  tuning::BlendedLoop loop;
  std::mt19937_64 g(5);
  std::normal_distribution<double> N;
  const VectorXd t = (VectorXd(3) << 1024.0, 1.0, 1.0 / 1024).finished();
  for (int i = 0; i < 2; ++i) {
    MatrixXd A(3, 3), B(3, 1), K(1, 3);
    for (int k = 0; k < 9; ++k) A.data()[k] = 0.5 * N(g);
    for (int k = 0; k < 3; ++k) B(k) = N(g), K(k) = 0.1 * N(g);
    loop.A.push_back(t.asDiagonal() * A * t.cwiseInverse().asDiagonal());
    loop.B.push_back(t.asDiagonal() * B);
    loop.K.push_back(K * t.cwiseInverse().asDiagonal());
  }
  const VectorXd d = tuning::balancing_scaling(loop);
  for (int k = 0; k < 3; ++k) {
    int e = 0;
    EXPECT_EQ(std::frexp(d[k], &e), 0.5) << "power of two";
  }
  const VectorXd ratio = d.cwiseQuotient(t) / (d[1] / t[1]);  // D is defined up to a common factor
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(ratio[k], 1.0 / 16) << k;
    EXPECT_LT(ratio[k], 16.0) << k;
  }
}

TEST(Certify, RejectsBadInputNamingIt) {
  tuning::BlendedLoop loop;
  EXPECT_THROW(tuning::certify(loop), tuning::TuningError);
  loop.A = {MatrixXd::Identity(2, 2)};
  loop.B = {MatrixXd::Ones(2, 1)};
  loop.K = {MatrixXd::Ones(1, 3)};
  try {
    tuning::certify(loop);
    FAIL();
  } catch (const tuning::TuningError& e) {
    EXPECT_NE(std::string(e.what()).find("region 1"), std::string::npos) << e.what();
  }
  loop.K = {MatrixXd::Ones(1, 2)};
  loop.A[0](0, 0) = std::nan("");
  EXPECT_THROW(tuning::certify(loop), tuning::TuningError);
  tuning::CertifySettings s;
  s.margin = 0;
  EXPECT_THROW(tuning::validate(s), tuning::TuningError);
  s = {};
  s.conditions = {Condition::QuadraticTuan, Condition::QuadraticTuan};
  EXPECT_THROW(tuning::validate(s), tuning::TuningError);
  auto t = analytical_tuning();
  t.regions.pop_back();  // a tuning of 3 regions for the 4 vertices
  try {
    tuning::blended_loop(default_config(), t);
    FAIL();
  } catch (const tuning::TuningError& e) {
    EXPECT_NE(std::string(e.what()).find("3 regions for model 'qtw' of 4 vertices"), std::string::npos) << e.what();
  }
  t = analytical_tuning();
  t.regions[2].lambda.resize(2);
  try {
    tuning::blended_loop(default_config(), t);
    FAIL();
  } catch (const tuning::TuningError& e) {
    EXPECT_NE(std::string(e.what()).find("tuning region 3"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- tsmpc-tune certify
namespace {
int run_tune(const std::string& args, std::string* out = nullptr) {
  const auto file = std::filesystem::temp_directory_path() / ("tsmpc_certify_out_" + std::to_string(::getpid()));
  const std::string cmd = std::string(TSMPC_TUNE_EXE) + " " + args + " >" + file.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  if (out) {
    std::ifstream f(file);
    out->assign(std::istreambuf_iterator<char>(f), {});
  }
  std::filesystem::remove(file);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
}  // namespace

TEST(CertifyCli, ExitCodesAndVerdicts) {
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc_certify_cli_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string cfg = TSMPC_DEFAULT_CONFIG;
  const auto a = (dir / "a.yaml").string(), p = (dir / "p.yaml").string();
  std::string out;
  // the tuners put the verdict in their diagnostics
  ASSERT_EQ(run_tune("analytical --config " + cfg + " --out " + a), 0);
  const YAML::Node na = YAML::LoadFile(a);
  ASSERT_TRUE(na["diagnostics"]["certificate"]["certified"]) << "no certificate in the diagnostics";
  EXPECT_TRUE(na["diagnostics"]["certificate"]["certified"].as<bool>());
  EXPECT_EQ(na["diagnostics"]["certificate"]["condition"].as<std::string>(), "quadratic_tanaka_wang");
  ASSERT_EQ(run_tune("pso --config " + cfg + " --out " + p + " --population 6 --iterations 4 --seed 42 -q"), 0);
  EXPECT_FALSE(YAML::LoadFile(p)["diagnostics"]["certificate"]["certified"].as<bool>());
  // certify: 0 certified, 1 not certified, 2 bad input
  EXPECT_EQ(run_tune("certify " + a + " --config " + cfg + " --stop-at-first --tolerance 1e-2", &out), 0) << out;
  EXPECT_NE(out.find("verdict: certified by quadratic, Tanaka-Wang"), std::string::npos) << out;
  EXPECT_NE(out.find("certify: quadratic, Tanaka-Wang relaxation"), std::string::npos) << "progress lines: " << out;
  EXPECT_EQ(run_tune("certify " + p + " --config " + cfg + " --no-bisect -q", &out), 1) << out;
  EXPECT_NE(out.find("verdict: not certified"), std::string::npos) << out;
  EXPECT_EQ(run_tune("certify " + (dir / "missing.yaml").string() + " --config " + cfg, &out), 2);
  EXPECT_NE(out.find("missing.yaml"), std::string::npos) << out;
  EXPECT_EQ(run_tune("certify " + a + " --config /nonexistent.yaml", &out), 2);
  EXPECT_NE(out.find("/nonexistent.yaml"), std::string::npos) << out;
  EXPECT_EQ(run_tune("certify " + a + " --config " + cfg + " --margin 0", &out), 2);
  EXPECT_NE(out.find("margin"), std::string::npos) << out;
  EXPECT_EQ(run_tune("certify " + a + " --config " + cfg + " --max-premise-step 0,0.1", &out), 2);
  EXPECT_NE(out.find("--max-premise-step"), std::string::npos) << out;
  EXPECT_EQ(run_tune("certify --config " + cfg, &out), 2);  // no tuning file
  std::filesystem::remove_all(dir);
}
