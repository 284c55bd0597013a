// The quadruple-tank process (deploy/models/quadruple-tank.yaml, Johansson 2000) in the control
// library, at both operating points of its shipped scenarios: every local QP of a run satisfies
// its KKT conditions, the plant's trajectory is a fine RK4 of Johansson's equations written out
// here (with the parameters of each phase), and the loop tracks without offset when the
// simulated tanks are not the model's (outflow areas and valve splits off by several per cent).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include "control/closed_loop.hpp"
#include "control/config.hpp"
#include "kkt_run.hpp"

using namespace tsmpc::control;

namespace qt_test {

const std::string kMinPhase = TSMPC_SOURCE_DIR "/deploy/config/quadtank-min-phase.yaml";
const std::string kNonMinPhase = TSMPC_SOURCE_DIR "/deploy/config/quadtank-nonmin-phase.yaml";

// Johansson's eq. 1, Table I (areas in cm^2, g in cm/s^2) with the pump gains and valve splits
// of a phase.
struct Tanks {
  double k1, k2, g1, g2;
  std::array<double, 4> a{0.071, 0.057, 0.071, 0.057};
};
constexpr double kA1 = 28, kA2 = 32, kA3 = 28, kA4 = 32, kG = 981;

Eigen::Vector4d f(const Tanks& p, const Eigen::Vector4d& h, const Eigen::VectorXd& v) {
  const auto q = [&](int i) { return p.a[static_cast<std::size_t>(i)] * std::sqrt(2 * kG * h[i]); };
  return {(-q(0) + q(2) + p.g1 * p.k1 * v[0]) / kA1, (-q(1) + q(3) + p.g2 * p.k2 * v[1]) / kA2,
          (-q(2) + (1 - p.g2) * p.k2 * v[1]) / kA3, (-q(3) + (1 - p.g1) * p.k1 * v[0]) / kA4};
}

Eigen::Vector4d rk4(const Tanks& p, Eigen::Vector4d h, const Eigen::VectorXd& v, double dt, int n) {
  const double s = dt / n;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector4d k1 = f(p, h, v), k2 = f(p, h + 0.5 * s * k1, v), k3 = f(p, h + 0.5 * s * k2, v),
                          k4 = f(p, h + s * k3, v);
    h += s / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return h;
}

}  // namespace qt_test

using qt_test::kMinPhase;
using qt_test::kNonMinPhase;
using qt_test::Tanks;

TEST(QuadrupleTank, EveryLocalQpOfBothPhasesSatisfiesKkt) {
  for (const auto& file : {kMinPhase, kNonMinPhase}) {
    SCOPED_TRACE(file);
    const SystemConfig cfg = load_system_config(file);
    ASSERT_EQ(cfg.model->nv(), 16);
    long active = 0;
    tsmpc::test::expect_kkt_along_run(cfg, 120, active);  // the first step of y1 and the first of y2
    EXPECT_GT(active, 0) << "the rate bound binds on the first moves";
  }
}

TEST(QuadrupleTank, ThePlantIsJohanssonsEquationsAtBothPhases) {
  const std::array<std::pair<std::string, Tanks>, 2> phases{
      {{kMinPhase, Tanks{3.33, 3.35, 0.70, 0.60}}, {kNonMinPhase, Tanks{3.14, 3.29, 0.43, 0.34}}}};
  for (const auto& [file, tanks] : phases) {
    SCOPED_TRACE(file);
    const SystemConfig cfg = load_system_config(file);
    const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
    ASSERT_EQ(r.steps.size(), 400u);
    Eigen::Vector4d h = cfg.scenario.x0;
    double worst = 0;
    for (const auto& s : r.steps) {
      worst = std::max(worst, (h - s.x_true).cwiseAbs().maxCoeff());
      h = qt_test::rk4(tanks, h, s.blend.u, cfg.scenario.Ts, 500);
    }
    worst = std::max(worst, (h - r.final_state).cwiseAbs().maxCoeff());
    EXPECT_LT(worst, 1e-8) << "cm";
    // Inside the sector the T-S model is exact: no membership was clamped.
    for (const auto& s : r.steps) EXPECT_FALSE(s.mem.outside()) << "k=" << s.step;
  }
}

// A plant that is not the model: outflow areas 5 % off (the lower tanks' larger, the upper
// tanks' smaller) and the valve splits 0.02 off (still minimum phase: gamma1 + gamma2 = 1.34).
// The embedded integrators of the augmented model remove the offset: each output is back on its
// reference before the next step.
TEST(QuadrupleTank, TracksWithoutOffsetWhenTheTanksAreNotTheModel) {
  SystemConfig cfg = load_system_config(kMinPhase);
  cfg.plant.scale = {{"a1", 1.05}, {"a2", 1.05}, {"a3", 0.95}, {"a4", 0.95}};
  cfg.plant.parameters = {{"gamma1", 0.72}, {"gamma2", 0.62}};
  ASSERT_FALSE(cfg.plant.nominal());
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  const SystemConfig nominal = load_system_config(kMinPhase);
  const ClosedLoopResult n = run_closed_loop(nominal, nominal.tuning);
  const Eigen::MatrixXd& C = cfg.model->C();
  double differs = 0;
  for (int k : {99, 199, 299, 399}) {  // the last sample before each change of the references
    const auto& s = r.steps[static_cast<std::size_t>(k)];
    const Eigen::VectorXd e = C * s.x_true - s.y_des;
    EXPECT_LT(e.cwiseAbs().maxCoeff(), 1e-4) << "k=" << k << " error " << e.transpose() << " V";
    differs = std::max(differs, (s.blend.u - n.steps[static_cast<std::size_t>(k)].blend.u).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(differs, 0.05) << "V: the pumps work against the mismatch";
}

// A mismatch whose steady state needs an upper tank below the sector's 1 cm (a3 8 % smaller and
// gamma2 0.03 lower starve tank 3): the soft level bound, priced far above the tracking error,
// holds tank 3 at 1 cm and the outputs stay off their references. The loop keeps the plant where
// its T-S model is exact rather than track.
TEST(QuadrupleTank, TheSoftLevelBoundWinsOverTrackingWhenTheSteadyStateLeavesTheSector) {
  SystemConfig cfg = load_system_config(kMinPhase);
  cfg.plant.scale = {{"a1", 1.08}, {"a2", 0.92}, {"a3", 0.92}, {"a4", 1.08}};
  cfg.plant.parameters = {{"gamma1", 0.67}, {"gamma2", 0.57}};
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  double h3_min = 1e9;
  for (const auto& s : r.steps) h3_min = std::min(h3_min, s.x_true[2]);
  EXPECT_GT(h3_min, 0.99);
  EXPECT_LT(h3_min, 1.0 + 1e-3);
  const auto& s = r.steps[199];
  EXPECT_GT((cfg.model->C() * s.x_true - s.y_des).cwiseAbs().maxCoeff(), 0.1);
}
