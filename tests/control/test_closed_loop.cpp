// The in-process closed loop on the default scenario: tracking, bounds, blend, determinism.
#include <gtest/gtest.h>

#include "control/closed_loop.hpp"
#include "default_config.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
namespace qtw = tsmpc::qtw;

using tsmpc::test::default_config;
using tsmpc::test::Same;
using tsmpc::test::vec;

TEST(ClosedLoop, DefaultScenarioTracksAllThreeReferences) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(r.steps.size(), 100u);
  const OutputVec ydes = cfg.scenario.references.back().y_des;
  ASSERT_EQ(ydes.size(), 3);
  ASSERT_EQ(r.final_state.size(), 6);
  const Eigen::Vector3d y(r.final_state[0], r.final_state[2], r.final_state[4]);
  for (int i = 0; i < cfg.model->ny(); ++i) EXPECT_LT(std::abs(ydes[i] - y[i]), 0.01 * std::abs(ydes[i])) << "axis " << i;
  // It actually moved through a transient (not trivially at the reference).
  EXPECT_LT(r.steps[5].x[0], 0.5 * ydes[0]);
}

TEST(ClosedLoop, BlendedCommandRespectsInputAndRateBoundsEveryStep) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  const double tol = 1e-12;
  int at_limit = 0;
  const int nu = cfg.model->nu(), nv = cfg.model->nv();
  for (const auto& s : r.steps) {
    ASSERT_EQ(s.blend.u.size(), nu);
    ASSERT_EQ(s.u_prev.size(), nu);
    ASSERT_EQ(s.status.size(), static_cast<std::size_t>(nv));
    const InputVec du = s.blend.u - s.u_prev;
    for (int i = 0; i < nu; ++i) {
      EXPECT_LE(s.blend.u[i], cfg.bounds.u_max[i] + tol);
      EXPECT_GE(s.blend.u[i], cfg.bounds.u_min[i] - tol);
      EXPECT_LE(du[i], cfg.bounds.du_max[i] + tol);
      EXPECT_GE(du[i], cfg.bounds.du_min[i] - tol);
      at_limit += std::abs(du[i] - cfg.bounds.du_max[i]) < 1e-9 || std::abs(du[i] - cfg.bounds.du_min[i]) < 1e-9;
    }
    for (int j = 0; j < nv; ++j) EXPECT_EQ(s.status[j], UpdateStatus::Ok);
    EXPECT_FALSE(s.blend.degraded);
  }
  EXPECT_GT(at_limit, 3);  // the bounds are active during the transient
}

TEST(ClosedLoop, CvodeMatchesFineFixedStepReplayOfTheCommands) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  qtw::Vec6 x = cfg.scenario.x0;
  double worst = 0;
  for (const auto& s : r.steps) {
    ASSERT_EQ(s.x.size(), 6);
    ASSERT_EQ(s.blend.u.size(), 3);
    worst = std::max(worst, (x - s.x).cwiseAbs().maxCoeff());
    x = qtw::rk4_advance(tsmpc::test::vehicle_of(*cfg.model), x, qtw::Vec3(s.blend.u), cfg.scenario.Ts, 1000);
  }
  ASSERT_EQ(r.final_state.size(), 6);
  worst = std::max(worst, (x - r.final_state).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 1e-8);
}

TEST(ClosedLoop, Deterministic) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult a = run_closed_loop(cfg, cfg.tuning), b = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (std::size_t k = 0; k < a.steps.size(); ++k) {
    EXPECT_TRUE(Same(a.steps[k].x, b.steps[k].x));
    EXPECT_TRUE(Same(a.steps[k].blend.u, b.steps[k].blend.u));
  }
}

TEST(ClosedLoop, ScheduledSwapChangesOnlyFromItsStep) {
  const SystemConfig cfg = default_config();
  ClosedLoopOptions opt;
  TuningChange ch{30, cfg.tuning.regions[1]};
  ch.tuning.lambda.setConstant(0.05);
  opt.changes.push_back(ch);
  const ClosedLoopResult base = run_closed_loop(cfg, cfg.tuning), sw = run_closed_loop(cfg, cfg.tuning, opt);
  for (int k = 0; k < 30; ++k) EXPECT_TRUE(Same(base.steps[k].blend.u, sw.steps[k].blend.u));
  ASSERT_EQ(base.steps[30].local[1].u.size(), 3);
  ASSERT_EQ(sw.steps[30].local[1].u.size(), 3);
  EXPECT_FALSE(Same(base.steps[30].local[1].u, sw.steps[30].local[1].u));
}

TEST(Blend, ConvexCombinationAndDegradedModes) {
  const Weights mu = vec({0.1, 0.2, 0.3, 0.4});
  const InputVec up = vec({0.01, 0.02, 0.03});
  const std::vector<InputVec> ul{vec({1, 0, 0}), vec({0, 1, 0}), vec({0, 0, 1}), vec({1, 1, 1})};
  BlendResult b = blend(mu, ul, all_regions(4), up);
  EXPECT_FALSE(b.degraded);
  ASSERT_EQ(b.u.size(), 3);
  EXPECT_LT((b.u - vec({0.5, 0.6, 0.7})).norm(), 1e-15);
  EXPECT_EQ(b.regions_mask, 0xFu);
  EXPECT_TRUE(Same(b.weights, mu));
  // Region 4 missing: renormalise over 1..3 (weights 1/6, 2/6, 3/6).
  b = blend(mu, ul, 0x7, up);
  EXPECT_TRUE(b.degraded);
  EXPECT_FALSE(b.held);
  ASSERT_EQ(b.u.size(), 3);
  EXPECT_LT((b.u - vec({1.0 / 6, 2.0 / 6, 3.0 / 6})).norm(), 1e-15);
  EXPECT_EQ(b.regions_mask, 0x7u);
  // None answered: hold, du = 0.
  b = blend(mu, ul, 0x0, up);
  EXPECT_TRUE(b.held);
  EXPECT_TRUE(Same(b.u, up));
  EXPECT_TRUE(Same(b.du, InputVec::Zero(3)));
  // Only a zero-weight region answered: hold as well.
  b = blend(vec({0, 0, 0, 1}), ul, 0x1, up);
  EXPECT_TRUE(b.held);
  EXPECT_TRUE(Same(b.u, up));
  // A missing zero-weight region does not degrade the blend.
  b = blend(vec({0, 0, 0.5, 0.5}), ul, 0xC, up);
  EXPECT_FALSE(b.degraded);
}

// The blend is sized by its arguments: two regions of one input, and a region without a command
// (u_local shorter than mu) is missing even when its bit is set.
TEST(Blend, AnyNumberOfRegionsAndInputs) {
  const InputVec up = vec({0.5});
  std::vector<InputVec> ul{vec({1.0}), vec({3.0})};
  BlendResult b = blend(vec({0.25, 0.75}), ul, all_regions(2), up);
  EXPECT_FALSE(b.degraded);
  EXPECT_TRUE(Same(b.u, vec({0.25 * 1.0 + 0.75 * 3.0})));
  EXPECT_TRUE(Same(b.du, vec({0.25 * 1.0 + 0.75 * 3.0 - 0.5})));
  EXPECT_EQ(b.weights.size(), 2);
  EXPECT_EQ(b.regions_mask, 0x3u);
  ul.pop_back();
  b = blend(vec({0.25, 0.75}), ul, all_regions(2), up);
  EXPECT_TRUE(b.degraded);
  EXPECT_TRUE(Same(b.u, vec({1.0})));
  EXPECT_EQ(b.regions_mask, 0x1u);
  // 64 regions, the most a model has: every bit of the mask.
  std::vector<InputVec> many(64, vec({2.0}));
  const Weights even = Weights::Constant(64, 1.0 / 64);
  b = blend(even, many, all_regions(64), up);
  EXPECT_FALSE(b.degraded);
  EXPECT_EQ(b.regions_mask, ~RegionMask{0});
  EXPECT_NEAR(b.u[0], 2.0, 1e-14);
  EXPECT_EQ(all_regions(0), 0u);
  EXPECT_EQ(all_regions(4), 0xFu);
}
