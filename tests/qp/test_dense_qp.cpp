// Tests of the hand-written Goldfarb-Idnani solver against the independent KKT oracle,
// closed forms and brute-force active-set enumeration.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "allocation_counter.hpp"
#include "qp/dense_qp.hpp"
#include "qp/kkt.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using tsmpc::qp::check_kkt;
using tsmpc::qp::DenseQpSolver;
using tsmpc::qp::QpInfo;
using tsmpc::qp::QpSettings;
using tsmpc::qp::QpStatus;

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Problem {
  MatrixXd G;
  VectorXd g;
  MatrixXd A;
  VectorXd lb;
  VectorXd ub;
  VectorXd x_feasible;  // a point satisfying every row
};

MatrixXd random_matrix(int rows, int cols, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  MatrixXd M(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) M(i, j) = normal(rng);
  return M;
}

VectorXd random_vector(int n, std::mt19937& rng) { return random_matrix(n, 1, rng).col(0); }

MatrixXd random_spd(int n, std::mt19937& rng) {
  const MatrixXd M = random_matrix(n, n, rng);
  return M.transpose() * M + 0.1 * MatrixXd::Identity(n, n);
}

// MPC-shaped rows: boxes on single variables, cumulative sums (integrated inputs), dense rows.
// Bounds are placed around a random feasible point, some one-sided, and g pulls the
// unconstrained minimum far outside so that many rows become active.
Problem mpc_problem(int n, int dense_rows, unsigned seed, double one_sided_fraction = 0.2) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Problem p;
  p.G = random_spd(n, rng);
  const int m = 2 * n + dense_rows;
  p.A = MatrixXd::Zero(m, n);
  p.A.topRows(n).setIdentity();
  for (int i = 0; i < n; ++i) p.A.row(n + i).head(i + 1).setOnes();
  p.A.bottomRows(dense_rows) = random_matrix(dense_rows, n, rng);
  p.x_feasible = random_vector(n, rng);
  const VectorXd v = p.A * p.x_feasible;
  p.lb.resize(m);
  p.ub.resize(m);
  for (int i = 0; i < m; ++i) {
    p.lb(i) = v(i) - (0.05 + unit(rng));
    p.ub(i) = v(i) + (0.05 + unit(rng));
    const double coin = unit(rng);
    if (coin < 0.5 * one_sided_fraction) p.lb(i) = -kInf;
    else if (coin < one_sided_fraction) p.ub(i) = kInf;
  }
  const VectorXd x_target = p.x_feasible + 3.0 * random_vector(n, rng);
  p.g = -p.G * x_target;
  return p;
}

double objective(const Problem& p, const VectorXd& x) { return 0.5 * x.dot(p.G * x) + p.g.dot(x); }

// KKT residual relative to the magnitudes that enter it.
double relative_kkt(const Problem& p, const VectorXd& x, const VectorXd& y) {
  const double scale = 1.0 + p.g.lpNorm<Eigen::Infinity>() + p.G.cwiseAbs().maxCoeff() * x.lpNorm<Eigen::Infinity>() +
                       p.A.cwiseAbs().maxCoeff() * y.lpNorm<Eigen::Infinity>();
  return check_kkt(p.G, p.g, p.A, p.lb, p.ub, x, y).max() / scale;
}

// Independent optimum for tiny problems: every candidate active set (rows and sides, at most n
// rows, linearly independent) gives the minimiser on its affine set; the QP optimum is the best
// feasible candidate.
struct BruteForce {
  double objective = kInf;
  VectorXd x;
};

BruteForce brute_force(const Problem& p) {
  const int n = static_cast<int>(p.G.rows());
  const int m = static_cast<int>(p.A.rows());
  BruteForce best;
  for (unsigned mask = 0; mask < (1u << m); ++mask) {
    const int k = __builtin_popcount(mask);
    if (k > n) continue;
    for (unsigned sides = 0; sides < (1u << k); ++sides) {
      MatrixXd As(k, n);
      VectorXd bs(k);
      bool usable = true;
      for (int i = 0, r = 0; i < m; ++i) {
        if (!(mask & (1u << i))) continue;
        const double b = (sides & (1u << r)) ? p.ub(i) : p.lb(i);
        usable = usable && std::isfinite(b);
        As.row(r) = p.A.row(i);
        bs(r) = b;
        ++r;
      }
      if (!usable || (k > 0 && Eigen::FullPivLU<MatrixXd>(As).rank() < k)) continue;
      MatrixXd K = MatrixXd::Zero(n + k, n + k);
      K.topLeftCorner(n, n) = p.G;
      K.topRightCorner(n, k) = As.transpose();
      K.bottomLeftCorner(k, n) = As;
      VectorXd rhs(n + k);
      rhs << -p.g, bs;
      const VectorXd x = K.fullPivLu().solve(rhs).head(n);
      const VectorXd ax = p.A * x;
      bool feasible = true;
      for (int i = 0; i < m; ++i) feasible = feasible && ax(i) >= p.lb(i) - 1e-9 && ax(i) <= p.ub(i) + 1e-9;
      if (feasible && objective(p, x) < best.objective) {
        best.objective = objective(p, x);
        best.x = x;
      }
    }
  }
  return best;
}

QpSettings cold_settings() {
  QpSettings s;
  s.warm_start = false;
  return s;
}

// ---- 1. Unconstrained --------------------------------------------------------------------------

TEST(DenseQp, UnconstrainedMatchesClosedForm) {
  std::mt19937 rng(1);
  const int n = 8;
  const MatrixXd G = random_spd(n, rng);
  const VectorXd g = random_vector(n, rng);
  const VectorXd expected = -G.llt().solve(g);

  // No rows at all.
  DenseQpSolver empty(G, MatrixXd(0, n));
  const QpInfo info0 = empty.solve(g, VectorXd(0), VectorXd(0));
  ASSERT_EQ(info0.status, QpStatus::Solved);
  EXPECT_LT((empty.x() - expected).lpNorm<Eigen::Infinity>(), 1e-12);

  // Rows whose bounds are all infinite.
  const MatrixXd A = random_matrix(20, n, rng);
  DenseQpSolver solver(G, A);
  const VectorXd inf_lb = VectorXd::Constant(20, -kInf);
  const VectorXd inf_ub = VectorXd::Constant(20, kInf);
  const QpInfo info1 = solver.solve(g, inf_lb, inf_ub);
  ASSERT_EQ(info1.status, QpStatus::Solved);
  EXPECT_LT((solver.x() - expected).lpNorm<Eigen::Infinity>(), 1e-12);
  EXPECT_EQ(info1.active_constraints, 0);
  EXPECT_TRUE(solver.y().isZero(0.0));

  // Finite bounds that the unconstrained minimum satisfies with margin.
  const VectorXd ax = A * expected;
  const QpInfo info2 = solver.solve(g, ax.array() - 1.0, ax.array() + 1.0);
  ASSERT_EQ(info2.status, QpStatus::Solved);
  EXPECT_LT((solver.x() - expected).lpNorm<Eigen::Infinity>(), 1e-12);
  EXPECT_EQ(info2.iterations, 0);
  EXPECT_EQ(info2.active_constraints, 0);
  EXPECT_NEAR(info2.objective, 0.5 * expected.dot(G * expected) + g.dot(expected), 1e-12);
}

// ---- 2. Random MPC-shaped problems -------------------------------------------------------------

TEST(DenseQp, RandomMpcProblemsSatisfyKkt) {
  const int n = 16;
  int total_active = 0;
  for (int dense_rows : {28, 100, 268}) {
    for (unsigned seed = 0; seed < 10; ++seed) {
      const Problem p = mpc_problem(n, dense_rows, 1000u * static_cast<unsigned>(dense_rows) + seed);
      DenseQpSolver solver(p.G, p.A);
      const QpInfo info = solver.solve(p.g, p.lb, p.ub);
      SCOPED_TRACE(testing::Message() << "dense_rows " << dense_rows << " seed " << seed);
      ASSERT_EQ(info.status, QpStatus::Solved) << tsmpc::qp::to_string(info.status);
      EXPECT_LT(relative_kkt(p, solver.x(), solver.y()), 1e-8);
      EXPECT_LT(info.primal_residual, 1e-8);
      EXPECT_LT(info.dual_residual, 1e-8 * (1.0 + p.g.lpNorm<Eigen::Infinity>()));
      EXPECT_NEAR(info.objective, objective(p, solver.x()), 1e-9 * (1.0 + std::abs(info.objective)));
      // The optimum cannot be worse than the known feasible point.
      EXPECT_LE(info.objective, objective(p, p.x_feasible) + 1e-9);
      EXPECT_GT(info.active_constraints, 0);
      total_active += info.active_constraints;
    }
  }
  EXPECT_GT(total_active, 30 * 3);  // the problems really are constrained
}

TEST(DenseQp, TinyProblemsMatchBruteForce) {
  for (unsigned seed = 0; seed < 40; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    Problem p;
    const int n = 3;
    const int m = 7;
    p.G = random_spd(n, rng);
    p.A = random_matrix(m, n, rng);
    p.x_feasible = random_vector(n, rng);
    const VectorXd v = p.A * p.x_feasible;
    p.lb = v.array() - 0.3 * unit(rng) - 0.01;
    p.ub = v.array() + 0.3 * unit(rng) + 0.01;
    p.lb(1) = -kInf;
    p.ub(2) = kInf;
    p.g = -p.G * (p.x_feasible + 3.0 * random_vector(n, rng));

    DenseQpSolver solver(p.G, p.A);
    const QpInfo info = solver.solve(p.g, p.lb, p.ub);
    const BruteForce best = brute_force(p);
    SCOPED_TRACE(testing::Message() << "seed " << seed);
    ASSERT_EQ(info.status, QpStatus::Solved);
    ASSERT_TRUE(std::isfinite(best.objective));
    EXPECT_NEAR(info.objective, best.objective, 1e-9 * (1.0 + std::abs(best.objective)));
    EXPECT_LT((solver.x() - best.x).lpNorm<Eigen::Infinity>(), 1e-7);
    EXPECT_LT(relative_kkt(p, solver.x(), solver.y()), 1e-10);
  }
}

// ---- 3. Warm start -----------------------------------------------------------------------------

TEST(DenseQp, WarmStartMatchesColdStartWithFewerIterations) {
  const Problem p = mpc_problem(16, 100, 77);
  std::mt19937 rng(78);
  const VectorXd delta = 0.02 * p.g.lpNorm<Eigen::Infinity>() * random_vector(16, rng) / 16.0;

  DenseQpSolver warm(p.G, p.A);
  DenseQpSolver cold(p.G, p.A, cold_settings());
  int warm_iterations = 0;
  int cold_iterations = 0;
  int reused = 0;
  for (int k = 0; k < 50; ++k) {
    const VectorXd g = p.g + static_cast<double>(k) * delta;
    const QpInfo wi = warm.solve(g, p.lb, p.ub);
    const QpInfo ci = cold.solve(g, p.lb, p.ub);
    ASSERT_EQ(wi.status, QpStatus::Solved);
    ASSERT_EQ(ci.status, QpStatus::Solved);
    EXPECT_EQ(ci.warm_start_constraints, 0);
    EXPECT_LT((warm.x() - cold.x()).lpNorm<Eigen::Infinity>(), 1e-9) << "k = " << k;
    EXPECT_LT((warm.y() - cold.y()).lpNorm<Eigen::Infinity>(), 1e-7) << "k = " << k;
    warm_iterations += wi.iterations;
    cold_iterations += ci.iterations;
    reused += wi.warm_start_constraints;
  }
  EXPECT_GT(reused, 0);
  EXPECT_LT(warm_iterations, cold_iterations);
  EXPECT_LT(2 * warm_iterations, cold_iterations);  // and substantially so on a slow sequence

  // Forgetting the active set brings back the cold behaviour.
  warm.reset_warm_start();
  const QpInfo after_reset = warm.solve(p.g, p.lb, p.ub);
  EXPECT_EQ(after_reset.warm_start_constraints, 0);
  EXPECT_EQ(after_reset.iterations, cold.solve(p.g, p.lb, p.ub).iterations);
}

// ---- 4. Infeasibility --------------------------------------------------------------------------

TEST(DenseQp, ContradictoryBoundsAreInfeasible) {
  const MatrixXd G = MatrixXd::Identity(2, 2);
  const VectorXd g = VectorXd::Zero(2);
  // x1 >= 1 and x1 <= 0 through two separate rows.
  MatrixXd A(2, 2);
  A << 1, 0, 1, 0;
  DenseQpSolver solver(G, A);
  EXPECT_EQ(solver.solve(g, Eigen::Vector2d(1.0, -kInf), Eigen::Vector2d(kInf, 0.0)).status,
            QpStatus::Infeasible);
  // The same rows with compatible bounds solve afterwards (no state left behind).
  const QpInfo ok = solver.solve(g, Eigen::Vector2d(1.0, -kInf), Eigen::Vector2d(kInf, 2.0));
  ASSERT_EQ(ok.status, QpStatus::Solved);
  EXPECT_NEAR(solver.x()(0), 1.0, 1e-12);
}

TEST(DenseQp, UnreachableLowerBoundIsInfeasible) {
  // x1 + x2 >= 3 with x1 <= 1, x2 <= 1 (and a harmless third variable).
  const MatrixXd G = MatrixXd::Identity(3, 3);
  MatrixXd A(3, 3);
  A << 1, 1, 0, 1, 0, 0, 0, 1, 0;
  DenseQpSolver solver(G, A);
  const VectorXd g = VectorXd::Zero(3);
  const QpInfo info = solver.solve(g, Eigen::Vector3d(3.0, -kInf, -kInf), Eigen::Vector3d(kInf, 1.0, 1.0));
  EXPECT_EQ(info.status, QpStatus::Infeasible);
  EXPECT_GT(info.primal_residual, 0.5);
  // Relaxing the requirement to 2 makes it feasible with x = (1, 1, 0).
  ASSERT_EQ(solver.solve(g, Eigen::Vector3d(2.0, -kInf, -kInf), Eigen::Vector3d(kInf, 1.0, 1.0)).status,
            QpStatus::Solved);
  EXPECT_LT((solver.x() - Eigen::Vector3d(1.0, 1.0, 0.0)).norm(), 1e-10);
}

TEST(DenseQp, ContradictoryEqualitiesAreInfeasible) {
  const MatrixXd G = MatrixXd::Identity(2, 2);
  MatrixXd A(3, 2);
  A << 1, 1, 1, 1, 1, 0;
  DenseQpSolver solver(G, A);
  const VectorXd g = VectorXd::Zero(2);
  EXPECT_EQ(solver.solve(g, Eigen::Vector3d(1.0, 2.0, -kInf), Eigen::Vector3d(1.0, 2.0, kInf)).status,
            QpStatus::Infeasible);
  // x1 + x2 = 4 together with x1 <= 1 is feasible: x = (1, 3).
  ASSERT_EQ(solver.solve(g, Eigen::Vector3d(4.0, -kInf, -kInf), Eigen::Vector3d(4.0, kInf, 1.0)).status,
            QpStatus::Solved);
  EXPECT_LT((solver.x() - Eigen::Vector2d(1.0, 3.0)).norm(), 1e-12);
}

TEST(DenseQp, RandomOverConstrainedProblemsAreInfeasible) {
  // A feasible MPC problem made infeasible by demanding sum(x) beyond what the boxes allow.
  for (unsigned seed = 0; seed < 10; ++seed) {
    Problem p = mpc_problem(16, 40, 500 + seed, 0.0);
    const int last_cumsum = 2 * 16 - 1;  // row with all ones
    const double max_sum = p.ub.head(16).sum();
    p.lb(last_cumsum) = max_sum + 1.0;
    p.ub(last_cumsum) = kInf;
    DenseQpSolver solver(p.G, p.A);
    EXPECT_EQ(solver.solve(p.g, p.lb, p.ub).status, QpStatus::Infeasible) << "seed " << seed;
  }
}

// ---- 5. Equalities -----------------------------------------------------------------------------

TEST(DenseQp, EqualityRowsAreHonored) {
  for (unsigned seed = 0; seed < 10; ++seed) {
    Problem p = mpc_problem(16, 60, 900 + seed);
    // Pin five dense rows and one box row to their value at the feasible point.
    const VectorXd v = p.A * p.x_feasible;
    const int m = static_cast<int>(p.A.rows());
    const int eq_rows[] = {3, m - 1, m - 5, m - 10, m - 20, m - 30};
    for (int i : eq_rows) p.lb(i) = p.ub(i) = v(i);
    DenseQpSolver solver(p.G, p.A);
    const QpInfo info = solver.solve(p.g, p.lb, p.ub);
    SCOPED_TRACE(testing::Message() << "seed " << seed);
    ASSERT_EQ(info.status, QpStatus::Solved);
    const VectorXd ax = p.A * solver.x();
    for (int i : eq_rows) EXPECT_NEAR(ax(i), v(i), 1e-10 * (1.0 + std::abs(v(i))));
    EXPECT_LT(relative_kkt(p, solver.x(), solver.y()), 1e-8);
    EXPECT_GE(info.active_constraints, 6);
    // Equalities alone reduce to a linear system: compare against it with every bound removed.
    Problem eq_only = p;
    for (int i = 0; i < m; ++i) {
      if (p.lb(i) != p.ub(i)) {
        eq_only.lb(i) = -kInf;
        eq_only.ub(i) = kInf;
      }
    }
    MatrixXd Ae(6, 16);
    VectorXd be(6);
    for (int k = 0; k < 6; ++k) {
      Ae.row(k) = p.A.row(eq_rows[k]);
      be(k) = v(eq_rows[k]);
    }
    MatrixXd K = MatrixXd::Zero(22, 22);
    K.topLeftCorner(16, 16) = p.G;
    K.topRightCorner(16, 6) = Ae.transpose();
    K.bottomLeftCorner(6, 16) = Ae;
    VectorXd rhs(22);
    rhs << -p.g, be;
    const VectorXd x_eq = K.fullPivLu().solve(rhs).head(16);
    ASSERT_EQ(solver.solve(eq_only.g, eq_only.lb, eq_only.ub).status, QpStatus::Solved);
    EXPECT_LT((solver.x() - x_eq).lpNorm<Eigen::Infinity>(), 1e-9);
    EXPECT_EQ(solver.solve(eq_only.g, eq_only.lb, eq_only.ub).iterations, 0);
  }
}

TEST(DenseQp, EqualityWithNegativeMultiplierIsNeverDropped) {
  // min 1/2|x|^2 s.t. x1 = -1 (multiplier -1 < 0) and x1 + x2 >= 1, whose dual step pushes on
  // the equality's multiplier: x = (-1, 2), y = (-3, 2).
  const MatrixXd G = MatrixXd::Identity(2, 2);
  MatrixXd A(2, 2);
  A << 1, 0, 1, 1;
  DenseQpSolver solver(G, A);
  const QpInfo info = solver.solve(Eigen::Vector2d::Zero(), Eigen::Vector2d(-1.0, 1.0), Eigen::Vector2d(-1.0, kInf));
  ASSERT_EQ(info.status, QpStatus::Solved);
  EXPECT_EQ(info.iterations, 1);  // one addition, no drop of the equality and no re-add
  EXPECT_EQ(info.active_constraints, 2);
  EXPECT_LT((solver.x() - Eigen::Vector2d(-1.0, 2.0)).norm(), 1e-12);
  EXPECT_LT((solver.y() - Eigen::Vector2d(-3.0, 2.0)).norm(), 1e-12);
}

TEST(DenseQp, RedundantEqualityIsAccepted) {
  const MatrixXd G = MatrixXd::Identity(2, 2);
  MatrixXd A(2, 2);
  A << 1, 1, 2, 2;  // the same equality twice, scaled
  DenseQpSolver solver(G, A);
  const QpInfo info = solver.solve(Eigen::Vector2d(1.0, 0.0), Eigen::Vector2d(1.0, 2.0), Eigen::Vector2d(1.0, 2.0));
  ASSERT_EQ(info.status, QpStatus::Solved);
  // min 1/2|x|^2 + x1 s.t. x1 + x2 = 1  ->  x = (0, 1).
  EXPECT_LT((solver.x() - Eigen::Vector2d(0.0, 1.0)).norm(), 1e-12);
  EXPECT_LT(info.dual_residual, 1e-12);
}

// ---- 6. Invalid input and iteration limit ------------------------------------------------------

TEST(DenseQp, InvalidInputIsRejected) {
  const Problem p = mpc_problem(16, 40, 5);
  DenseQpSolver solver(p.G, p.A);
  const double nan = std::numeric_limits<double>::quiet_NaN();

  VectorXd g_nan = p.g;
  g_nan(3) = nan;
  EXPECT_EQ(solver.solve(g_nan, p.lb, p.ub).status, QpStatus::InvalidInput);

  VectorXd lb_nan = p.lb;
  lb_nan(7) = nan;
  EXPECT_EQ(solver.solve(p.g, lb_nan, p.ub).status, QpStatus::InvalidInput);

  VectorXd crossed = p.lb;
  crossed(10) = p.ub(10) + 1.0;
  if (!std::isfinite(p.ub(10))) crossed(10) = kInf;
  EXPECT_EQ(solver.solve(p.g, crossed, p.ub).status, QpStatus::InvalidInput);

  EXPECT_EQ(solver.solve(p.g.head(15), p.lb, p.ub).status, QpStatus::InvalidInput);
  EXPECT_EQ(solver.solve(p.g, p.lb, p.ub).status, QpStatus::Solved);
}

TEST(DenseQp, IterationLimitIsReported) {
  const Problem p = mpc_problem(16, 100, 6);
  DenseQpSolver full(p.G, p.A, cold_settings());
  const QpInfo reference = full.solve(p.g, p.lb, p.ub);
  ASSERT_EQ(reference.status, QpStatus::Solved);
  ASSERT_GT(reference.iterations, 1);

  QpSettings limited = cold_settings();
  limited.max_iterations = 1;
  DenseQpSolver solver(p.G, p.A, limited);
  const QpInfo info = solver.solve(p.g, p.lb, p.ub);
  EXPECT_EQ(info.status, QpStatus::MaxIterations);
  EXPECT_EQ(info.iterations, 1);
  EXPECT_GT(info.primal_residual, 1e-6);

  limited.max_iterations = reference.iterations;
  DenseQpSolver exact(p.G, p.A, limited);
  EXPECT_EQ(exact.solve(p.g, p.lb, p.ub).status, QpStatus::Solved);
}

TEST(DenseQp, ConstructorRejectsBadProblems) {
  MatrixXd not_spd(2, 2);
  not_spd << 1, 2, 2, 1;
  EXPECT_THROW(DenseQpSolver(not_spd, MatrixXd(0, 2)), std::invalid_argument);
  MatrixXd asymmetric(2, 2);
  asymmetric << 2, 1, 0, 2;
  EXPECT_THROW(DenseQpSolver(asymmetric, MatrixXd(0, 2)), std::invalid_argument);
  EXPECT_THROW(DenseQpSolver(MatrixXd::Identity(2, 2), MatrixXd::Ones(3, 4)), std::invalid_argument);
  EXPECT_THROW(DenseQpSolver(MatrixXd::Identity(2, 3), MatrixXd(0, 3)), std::invalid_argument);

  DenseQpSolver ok(MatrixXd::Identity(4, 4), MatrixXd::Ones(3, 4));
  EXPECT_EQ(ok.num_variables(), 4);
  EXPECT_EQ(ok.num_constraints(), 3);
  EXPECT_TRUE(ok.settings().warm_start);
  EXPECT_STREQ(tsmpc::qp::to_string(QpStatus::Infeasible), "Infeasible");
  EXPECT_EQ(QpInfo{}.status, QpStatus::NotSetUp);
}

// ---- 7. No heap allocation in solve() ----------------------------------------------------------

TEST(DenseQp, SolveDoesNotAllocate) {
  const Problem p = mpc_problem(16, 268, 8);
  DenseQpSolver solver(p.G, p.A);
  std::mt19937 rng(9);
  const VectorXd delta = 0.05 * random_vector(16, rng);
  VectorXd g = p.g;
  VectorXd lb_crossed = p.lb;
  lb_crossed(0) = p.ub(0) + 1.0;
  if (!std::isfinite(p.ub(0))) lb_crossed(0) = kInf;

  // Sanity: the counters do see Eigen's and operator new's allocations.
  {
    tsmpc::test::AllocationCount probe_count;
    const VectorXd probe = VectorXd::Ones(100);
    void* raw = ::operator new(16);  // a direct call, which the compiler may not elide
    ::operator delete(raw);
    EXPECT_GT(probe.sum(), 0.0);
    ASSERT_GE(probe_count.stop(), 2);
  }

  int solved = 0;
  tsmpc::test::AllocationCount count;
  for (int k = 0; k < 20; ++k) {
    g += delta;
    solved += solver.solve(g, p.lb, p.ub).status == QpStatus::Solved ? 1 : 0;
  }
  const QpStatus invalid = solver.solve(g, lb_crossed, p.ub).status;
  EXPECT_EQ(count.stop(), 0);
  EXPECT_EQ(solved, 20);
  EXPECT_EQ(invalid, QpStatus::InvalidInput);
}

// ---- The oracle itself -------------------------------------------------------------------------

TEST(KktCheck, DetectsWrongMultipliers) {
  // min 1/2 x^2 - 2x s.t. x <= 1: x = 1, y = -1 (upper bound active).
  const MatrixXd G = MatrixXd::Identity(1, 1);
  const VectorXd g = VectorXd::Constant(1, -2.0);
  const MatrixXd A = MatrixXd::Identity(1, 1);
  const VectorXd lb = VectorXd::Constant(1, -kInf);
  const VectorXd ub = VectorXd::Constant(1, 1.0);
  const VectorXd x = VectorXd::Constant(1, 1.0);
  EXPECT_LT(check_kkt(G, g, A, lb, ub, x, VectorXd::Constant(1, -1.0)).max(), 1e-15);
  EXPECT_NEAR(check_kkt(G, g, A, lb, ub, x, VectorXd::Constant(1, 1.0)).dual_infeasibility, 1.0, 1e-15);
  EXPECT_NEAR(check_kkt(G, g, A, lb, ub, x, VectorXd::Constant(1, 0.0)).stationarity, 1.0, 1e-15);
  EXPECT_NEAR(check_kkt(G, g, A, lb, ub, VectorXd::Constant(1, 2.0), VectorXd::Constant(1, 0.0)).primal_infeasibility,
              1.0, 1e-15);
  EXPECT_NEAR(check_kkt(G, g, A, lb, VectorXd::Constant(1, 3.0), x, VectorXd::Constant(1, -1.0)).complementarity, 2.0,
              1e-15);
}

}  // namespace
