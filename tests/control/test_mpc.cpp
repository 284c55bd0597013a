// The constrained local MPC: KKT of the real QPs of a run, the unconstrained limit, input handling.
#include <gtest/gtest.h>

#include "control/closed_loop.hpp"
#include "default_config.hpp"
#include "eigen_checks.hpp"
#include "kkt_run.hpp"

using namespace tsmpc::control;

using tsmpc::test::default_config;
using tsmpc::test::Same;

TEST(LocalMpc, EveryQpOfTheDefaultRunSatisfiesKkt) {
  const SystemConfig cfg = default_config();
  long active_rows_seen = 0;
  tsmpc::test::expect_kkt_along_run(cfg, cfg.scenario.steps, active_rows_seen);
  EXPECT_GT(active_rows_seen, 50);  // the default scenario really is constrained
}

TEST(LocalMpc, UnconstrainedLimitEqualsTheGainLaw) {
  SystemConfig cfg = default_config();
  cfg.bounds.u_min.setConstant(-1e6);
  cfg.bounds.u_max.setConstant(1e6);
  cfg.bounds.du_min.setConstant(-1e6);
  cfg.bounds.du_max.setConstant(1e6);
  cfg.bounds.x_min.setConstant(-std::numeric_limits<double>::infinity());
  cfg.bounds.x_max.setConstant(std::numeric_limits<double>::infinity());
  LocalMpc mpc(make_local_problem(cfg, cfg.tuning.regions[2]), cfg.qp);
  mpc.activate();
  EXPECT_EQ(mpc.num_soft_rows(), 0);
  const UnconstrainedGains g = unconstrained_gains(mpc.augmented(), mpc.prediction(), cfg.tuning.regions[2].lambda);
  const int nx = cfg.model->nx(), nu = cfg.model->nu(), ny = cfg.model->ny();
  MpcInput in{StateVec(nx), StateVec(nx), InputVec(nu), OutputVec(ny)};
  in.x << 0.1, 0.2, -0.1, 0.05, 0.3, -0.1;
  in.x_prev << 0.09, 0.19, -0.09, 0.04, 0.29, -0.08;
  in.u_prev << 0.01, -0.02, 0.005;
  in.y_des << 0.6, 0.5, 1.0;
  LocalControl out;
  ASSERT_EQ(mpc.update(in, out), UpdateStatus::Ok);
  Eigen::VectorXd xa(nx + ny);
  xa << in.x - in.x_prev, in.x[0], in.x[2], in.x[4];
  const Eigen::VectorXd du = g.K_y * in.y_des - g.K_mpc * xa;
  ASSERT_EQ(out.du.size(), nu);
  ASSERT_EQ(out.u.size(), nu);
  EXPECT_LT((out.du - du).norm(), 1e-10);
  EXPECT_LT((out.u - (in.u_prev + du)).norm(), 1e-10);
  EXPECT_EQ(out.iterations, 0);
}

TEST(LocalMpc, RespectsBoxesAndRejectsNaN) {
  const SystemConfig cfg = default_config();
  LocalMpc mpc(make_local_problem(cfg, cfg.tuning.regions[0]), cfg.qp);
  const int nx = cfg.model->nx(), nu = cfg.model->nu(), ny = cfg.model->ny();
  MpcInput in{StateVec::Zero(nx), StateVec::Zero(nx), InputVec::Zero(nu), OutputVec(ny)};
  in.y_des << 0.6, 0.5, 1.0;
  LocalControl out;
  EXPECT_EQ(mpc.update(in, out), UpdateStatus::NotActive);
  mpc.activate();
  ASSERT_EQ(mpc.update(in, out), UpdateStatus::Ok);
  ASSERT_EQ(out.du.size(), nu);
  for (int i = 0; i < nu; ++i) {
    EXPECT_LE(out.du[i], cfg.bounds.du_max[i] + 1e-12);
    EXPECT_GE(out.du[i], cfg.bounds.du_min[i] - 1e-12);
  }
  EXPECT_NEAR(out.du[0], cfg.bounds.du_max[0], 1e-12);  // large step: rate limit active
  in.x[3] = std::numeric_limits<double>::quiet_NaN();
  in.u_prev << 0.01, 0.02, 0.03;
  EXPECT_EQ(mpc.update(in, out), UpdateStatus::RejectedInput);
  EXPECT_TRUE(Same(out.du, InputVec::Zero(nu)));
  EXPECT_TRUE(Same(out.u, in.u_prev));  // holds, never acts on the bad sample
}

// Inputs of sizes other than the model's are refused like a bad sample: nothing is computed.
TEST(LocalMpc, RejectsInputsNotSizedForTheModel) {
  const SystemConfig cfg = default_config();
  LocalMpc mpc(make_local_problem(cfg, cfg.tuning.regions[0]), cfg.qp);
  mpc.activate();
  const int nx = cfg.model->nx(), nu = cfg.model->nu(), ny = cfg.model->ny();
  const MpcInput good{StateVec::Zero(nx), StateVec::Zero(nx), InputVec::Constant(nu, 0.01), OutputVec::Constant(ny, 0.5)};
  LocalControl out;
  ASSERT_EQ(mpc.update(good, out), UpdateStatus::Ok);
  for (int field = 0; field < 4; ++field) {
    MpcInput in = good;
    if (field == 0) in.x = StateVec::Zero(nx - 1);
    if (field == 1) in.x_prev = StateVec::Zero(nx + 1);
    if (field == 2) in.y_des = OutputVec::Constant(ny - 1, 0.5);
    if (field == 3) in.u_prev = InputVec::Zero(0);
    EXPECT_EQ(mpc.update(in, out), UpdateStatus::RejectedInput) << "field " << field;
    EXPECT_TRUE(Same(out.du, InputVec::Zero(nu))) << "field " << field;
    if (field < 3) {  // u(k-1) of the right size: held
      EXPECT_TRUE(Same(out.u, good.u_prev)) << "field " << field;
    }
  }
}

TEST(LocalMpc, SoftStateBoundHoldsTheRateOfRoll) {
  // Tighten |phi_dot| <= 0.2 rad/s: the closed loop must respect it up to a small soft violation.
  SystemConfig cfg = default_config();
  cfg.bounds.x_min[1] = -0.2;
  cfg.bounds.x_max[1] = 0.2;
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  double max_rate = 0;
  for (const auto& s : r.steps) max_rate = std::max(max_rate, std::abs(s.x[1]));
  const ClosedLoopResult free = run_closed_loop(default_config(), default_config().tuning);
  double free_rate = 0;
  for (const auto& s : free.steps) free_rate = std::max(free_rate, std::abs(s.x[1]));
  EXPECT_GT(free_rate, 0.4);        // without the bound the roll rate goes well beyond 0.2
  EXPECT_LT(max_rate, 0.2 * 1.05);  // the linear prediction is not the nonlinear plant: 5 % slack
}

TEST(LocalMpc, RejectsBadProblems) {
  const SystemConfig cfg = default_config();
  RegionTuning t = cfg.tuning.regions[0];
  t.np = t.nc;
  EXPECT_THROW(LocalMpc(make_local_problem(cfg, t), cfg.qp), std::invalid_argument);
  t = cfg.tuning.regions[0];
  t.lambda[4] = -1.0;
  EXPECT_THROW(LocalMpc(make_local_problem(cfg, t), cfg.qp), std::invalid_argument);
  t = cfg.tuning.regions[0];
  t.lambda.conservativeResize(7);
  EXPECT_THROW(LocalMpc(make_local_problem(cfg, t), cfg.qp), std::invalid_argument);
}
