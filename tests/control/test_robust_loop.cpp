// The closed loop on a plant that is not the model: offset-free tracking from the augmented
// (velocity-form) model's integral action, bounded error under a sine, saturation beyond the input
// bounds, determinism of seeded gusts and noise.
#include <gtest/gtest.h>

#include <cmath>

#include "control/closed_loop.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
using tsmpc::test::Same;
using tsmpc::test::vec;

namespace {

SystemConfig base(int steps) {
  SystemConfig c = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  c.scenario.steps = steps;
  return c;
}

Disturbance step_torque(double t, const InputVec& torque) {
  Disturbance d;
  d.kind = DisturbanceKind::Step;
  d.t = t;
  d.torque = torque;
  return d;
}

// max over samples from t_from on and over the three outputs of |y - y_des| (true outputs).
double max_error_from(const ClosedLoopResult& r, double t_from) {
  double e = 0;
  for (const auto& s : r.steps)
    if (s.t >= t_from - 1e-9) {
      EXPECT_EQ(s.y_des.size(), 3);
      EXPECT_EQ(s.x_true.size(), 6);
      for (int i = 0; i < s.y_des.size(); ++i) e = std::max(e, std::abs(s.x_true[2 * i] - s.y_des[i]));
    }
  return e;
}

}  // namespace

// Integral action: a constant torque step inside the input margins and +-30 % inertia error leave
// no steady-state error (lambda = 1, the default tuning).
class OffsetFree : public ::testing::TestWithParam<double> {};

TEST_P(OffsetFree, ConstantTorqueAndInertiaMismatchLeaveNoSteadyStateError) {
  SystemConfig cfg = base(250);
  const double s = GetParam();
  cfg.plant.scale["Ixx"] = s;
  cfg.plant.scale["Iyy"] = 2.0 - s;
  cfg.plant.scale["Izz"] = s;
  cfg.plant.disturbances.push_back(step_torque(3.05, vec({0.008, -0.006, 0.003})));
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  // The disturbance really moved the outputs away from the reference after the first transient.
  double kick = 0;
  for (const auto& st : r.steps)
    if (st.t > 3.05 && st.t < 6.0) kick = std::max(kick, std::abs(st.x_true[0] - st.y_des[0]));
  EXPECT_GT(kick, 1e-3);
  EXPECT_LT(max_error_from(r, 15.0), 1e-6) << "scale " << s;
  // u converges to the torque that cancels the disturbance.
  EXPECT_NEAR(r.steps.back().blend.u[0], -0.008, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(InertiaError, OffsetFree, ::testing::Values(0.7, 1.0, 1.3));

TEST(RobustLoop, SineDisturbanceLeavesABoundedError) {
  SystemConfig cfg = base(200);
  Disturbance d;
  d.kind = DisturbanceKind::Sine;
  d.amplitude = vec({0.002, 0.001, 0.0005});
  d.frequency_hz = 0.4;
  d.phase = 0.3;
  cfg.plant.disturbances.push_back(d);
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  const double e = max_error_from(r, 8.0);
  EXPECT_GT(e, 1e-5);   // a sine is not rejected exactly by an integrator
  EXPECT_LT(e, 0.02);   // but the error stays small and bounded
  // Bounded: the second half is no worse than the first half after the transient.
  double first = 0, second = 0;
  for (const auto& st : r.steps)
    for (int i = 0; i < st.y_des.size(); ++i) {
      const double err = std::abs(st.x_true[2 * i] - st.y_des[i]);
      if (st.t >= 8.0 && st.t < 14.0) first = std::max(first, err);
      if (st.t >= 14.0) second = std::max(second, err);
    }
  EXPECT_LT(second, 1.5 * first);
}

TEST(RobustLoop, TorqueBeyondTheInputBoundsSaturatesTheCommand) {
  SystemConfig cfg = base(150);
  // 0.08 N m on yaw against |u3| <= 0.05: no admissible command cancels it.
  cfg.plant.disturbances.push_back(step_torque(4.0, vec({0.0, 0.0, 0.08})));
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  int at_bound = 0;
  for (const auto& st : r.steps)
    if (std::abs(st.blend.u[2] - cfg.bounds.u_min[2]) < 1e-9) ++at_bound;
  EXPECT_GT(at_bound, 50);  // the command sits on its bound for the rest of the run
  const auto& last = r.steps.back();
  EXPECT_GT(std::abs(last.x_true[4] - last.y_des[2]), 0.1);  // and psi is lost, visibly
  for (const auto& st : r.steps) EXPECT_GE(st.blend.u[2], cfg.bounds.u_min[2] - 1e-12);
}

TEST(RobustLoop, SeededGustsAndNoiseAreReproducibleAndSeedDependent) {
  SystemConfig cfg = base(60);
  Disturbance g;
  g.kind = DisturbanceKind::Gust;
  g.sigma = vec({0.002, 0.002, 0.001});
  g.tau_s = 0.5;
  g.seed = 7;
  cfg.plant.disturbances.push_back(g);
  cfg.plant.sensors.noise_sigma = vec({0.001, 0.002, 0.001, 0.002, 0.001, 0.002});
  cfg.plant.sensors.seed = 3;
  const ClosedLoopResult a = run_closed_loop(cfg, cfg.tuning), b = run_closed_loop(cfg, cfg.tuning);
  for (std::size_t k = 0; k < a.steps.size(); ++k) {
    ASSERT_TRUE(Same(a.steps[k].x, b.steps[k].x));
    ASSERT_TRUE(Same(a.steps[k].x_true, b.steps[k].x_true));
    ASSERT_TRUE(Same(a.steps[k].blend.u, b.steps[k].blend.u));
  }
  // The loop acts on the measurement, which is not the true state.
  ASSERT_EQ(a.steps[10].x.size(), a.steps[10].x_true.size());
  EXPECT_FALSE(Same(a.steps[10].x, a.steps[10].x_true));
  cfg.plant.sensors.seed = 4;
  const ClosedLoopResult c = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(a.steps[10].x.size(), c.steps[10].x.size());
  EXPECT_FALSE(Same(a.steps[10].x, c.steps[10].x));
}

TEST(RobustLoop, PrebuiltControllersGiveTheSameRunBitForBit) {
  SystemConfig cfg = base(40);
  cfg.plant.scale["Ixx"] = 1.2;
  cfg.plant.disturbances.push_back(step_torque(0.55, vec({0.004, 0.0, -0.002})));
  const ClosedLoopResult a = run_closed_loop(cfg, cfg.tuning);
  Controllers ctl = make_controllers(cfg, cfg.tuning);
  run_closed_loop(cfg, ctl);  // a first run leaves a warm start behind; activate() forgets it
  const ClosedLoopResult b = run_closed_loop(cfg, ctl);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (std::size_t k = 0; k < a.steps.size(); ++k) {
    ASSERT_TRUE(Same(a.steps[k].blend.u, b.steps[k].blend.u)) << k;
    ASSERT_EQ(a.steps[k].local.size(), static_cast<std::size_t>(cfg.model->nv()));
    ASSERT_EQ(b.steps[k].local.size(), a.steps[k].local.size());
    for (std::size_t j = 0; j < a.steps[k].local.size(); ++j)
      ASSERT_EQ(a.steps[k].local[j].iterations, b.steps[k].local[j].iterations);
  }
  EXPECT_TRUE(Same(a.final_state, b.final_state));
}
