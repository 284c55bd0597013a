// The in-process closed loop on the default scenario: tracking, bounds, blend, determinism.
#include <gtest/gtest.h>

#include "control/closed_loop.hpp"
#include "default_config.hpp"

using namespace tsmpc::control;

using tsmpc::test::default_config;

TEST(ClosedLoop, DefaultScenarioTracksAllThreeReferences) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(r.steps.size(), 100u);
  const Vec3 ydes = cfg.scenario.references.back().y_des;
  const Vec3 y(r.final_state[0], r.final_state[2], r.final_state[4]);
  for (int i = 0; i < kNy; ++i) EXPECT_LT(std::abs(ydes[i] - y[i]), 0.01 * std::abs(ydes[i])) << "axis " << i;
  // It actually moved through a transient (not trivially at the reference).
  EXPECT_LT(r.steps[5].x[0], 0.5 * ydes[0]);
}

TEST(ClosedLoop, BlendedCommandRespectsInputAndRateBoundsEveryStep) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  const double tol = 1e-12;
  int at_limit = 0;
  for (const auto& s : r.steps) {
    const Vec3 du = s.blend.u - s.u_prev;
    for (int i = 0; i < kNu; ++i) {
      EXPECT_LE(s.blend.u[i], cfg.bounds.u_max[i] + tol);
      EXPECT_GE(s.blend.u[i], cfg.bounds.u_min[i] - tol);
      EXPECT_LE(du[i], cfg.bounds.du_max[i] + tol);
      EXPECT_GE(du[i], cfg.bounds.du_min[i] - tol);
      at_limit += std::abs(du[i] - cfg.bounds.du_max[i]) < 1e-9 || std::abs(du[i] - cfg.bounds.du_min[i]) < 1e-9;
    }
    for (int j = 0; j < kRegions; ++j) EXPECT_EQ(s.status[j], UpdateStatus::Ok);
    EXPECT_FALSE(s.blend.degraded);
  }
  EXPECT_GT(at_limit, 3);  // the bounds are active during the transient
}

TEST(ClosedLoop, CvodeMatchesFineFixedStepReplayOfTheCommands) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  Vec6 x = cfg.scenario.x0;
  double worst = 0;
  for (const auto& s : r.steps) {
    worst = std::max(worst, (x - s.x).cwiseAbs().maxCoeff());
    x = rk4_advance(tsmpc::test::vehicle_of(*cfg.model), x, s.blend.u, cfg.scenario.Ts, 1000);
  }
  worst = std::max(worst, (x - r.final_state).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 1e-8);
}

TEST(ClosedLoop, Deterministic) {
  const SystemConfig cfg = default_config();
  const ClosedLoopResult a = run_closed_loop(cfg, cfg.tuning), b = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (std::size_t k = 0; k < a.steps.size(); ++k) {
    EXPECT_EQ(a.steps[k].x, b.steps[k].x);
    EXPECT_EQ(a.steps[k].blend.u, b.steps[k].blend.u);
  }
}

TEST(ClosedLoop, ScheduledSwapChangesOnlyFromItsStep) {
  const SystemConfig cfg = default_config();
  ClosedLoopOptions opt;
  TuningChange ch{30, cfg.tuning.regions[1]};
  ch.tuning.lambda.setConstant(0.05);
  opt.changes.push_back(ch);
  const ClosedLoopResult base = run_closed_loop(cfg, cfg.tuning), sw = run_closed_loop(cfg, cfg.tuning, opt);
  for (int k = 0; k < 30; ++k) EXPECT_EQ(base.steps[k].blend.u, sw.steps[k].blend.u);
  EXPECT_NE(base.steps[30].local[1].u, sw.steps[30].local[1].u);
}

TEST(Blend, ConvexCombinationAndDegradedModes) {
  const Weights mu{0.1, 0.2, 0.3, 0.4};
  const Vec3 up(0.01, 0.02, 0.03);
  std::array<Vec3, kRegions> ul{Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1), Vec3(1, 1, 1)};
  BlendResult b = blend(mu, ul, kAllRegions, up);
  EXPECT_FALSE(b.degraded);
  EXPECT_LT((b.u - Vec3(0.5, 0.6, 0.7)).norm(), 1e-15);
  EXPECT_EQ(b.regions_mask, 0xF);
  // Region 4 missing: renormalise over 1..3 (weights 1/6, 2/6, 3/6).
  b = blend(mu, ul, 0x7, up);
  EXPECT_TRUE(b.degraded);
  EXPECT_FALSE(b.held);
  EXPECT_LT((b.u - Vec3(1.0 / 6, 2.0 / 6, 3.0 / 6)).norm(), 1e-15);
  EXPECT_EQ(b.regions_mask, 0x7);
  // None answered: hold, du = 0.
  b = blend(mu, ul, 0x0, up);
  EXPECT_TRUE(b.held);
  EXPECT_EQ(b.u, up);
  EXPECT_EQ(b.du, Vec3::Zero());
  // Only a zero-weight region answered: hold as well.
  b = blend(Weights{0, 0, 0, 1}, ul, 0x1, up);
  EXPECT_TRUE(b.held);
  EXPECT_EQ(b.u, up);
  // A missing zero-weight region does not degrade the blend.
  b = blend(Weights{0, 0, 0.5, 0.5}, ul, 0xC, up);
  EXPECT_FALSE(b.degraded);
}
