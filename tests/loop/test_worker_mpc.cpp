// tsmpc::loop::WorkerMpc: one region's answer to a plant state, on the real configuration.
#include <gtest/gtest.h>

#include <limits>

#include "control/config.hpp"
#include "fakes.hpp"
#include "loop/worker_mpc.hpp"

namespace loop = tsmpc::loop;
namespace msg = tsmpc::msg;
namespace control = tsmpc::control;

namespace {

struct Region2 {
  Region2()
      : cfg(control::load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml")),
        mpc(control::make_local_problem(cfg, cfg.tuning.regions[1]), cfg.qp),
        solver(mpc, 2, "oa2-primary", 10) {
    mpc.activate();
  }
  msg::PlantState state(uint32_t k) const { return tsmpc::loop::test::scenario_state(cfg, k, "run-1"); }
  control::SystemConfig cfg;
  control::LocalMpc mpc;
  loop::WorkerMpc solver;
  loop::test::RecordingReporter rep;
};

}  // namespace

TEST(WorkerMpc, AnswersAStateWithTheRegionsLocalControl) {
  Region2 r;
  const msg::LocalControl& a = r.solver.answer(r.state(3), r.rep);
  EXPECT_EQ(a.region(), 2);
  EXPECT_EQ(a.controller_id(), "oa2-primary");
  EXPECT_EQ(a.strength(), 10);
  EXPECT_EQ(a.run_id(), "run-1");
  EXPECT_EQ(a.step(), 3u);
  EXPECT_EQ(a.qp_status(), 0);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(a.u()[i], r.state(3).u_prev()[i] + a.du()[i]);
  EXPECT_EQ(r.solver.answered(), 1u);
  EXPECT_EQ(r.solver.failed(), 0u);
  EXPECT_TRUE(r.rep.events.empty());
}

TEST(WorkerMpc, AnUnsolvedStateIsAFaultAndHoldsTheLastCommand) {
  Region2 r;
  msg::PlantState s = r.state(4);
  s.x()[0] = std::numeric_limits<double>::quiet_NaN();
  const msg::LocalControl& a = r.solver.answer(s, r.rep);
  EXPECT_EQ(a.step(), 4u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(a.du()[i], 0.0);
    EXPECT_EQ(a.u()[i], s.u_prev()[i]);
  }
  EXPECT_EQ(r.solver.failed(), 1u);
  EXPECT_EQ(r.solver.answered(), 1u);
  ASSERT_EQ(r.rep.count(msg::RunEventKind::EVENT_FAULT), 1);
  EXPECT_EQ(r.rep.events[0].step(), 4u);
  EXPECT_NE(r.rep.events[0].text().to_string().find("local MPC: rejected_input"), std::string::npos)
      << r.rep.events[0].text().to_string();
  EXPECT_NE(r.rep.events[0].text().to_string().find("holding u(k-1)"), std::string::npos);
}

TEST(WorkerMpc, TheAnnouncedConfigurationIsTheRegionsTuning) {
  control::SystemConfig cfg = control::load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  const control::RegionTuning& t = cfg.tuning.regions[2];
  const msg::ControllerConfig cc = loop::controller_config(cfg, 3, "oa3-primary", 7, "tuning.yaml");
  EXPECT_EQ(cc.region(), 3);
  EXPECT_EQ(cc.controller_id(), "oa3-primary");
  EXPECT_EQ(cc.strength(), 7);
  EXPECT_EQ(cc.nc(), t.nc);
  EXPECT_EQ(cc.np(), t.np);
  EXPECT_EQ(cc.ts(), cfg.scenario.Ts);
  ASSERT_EQ(cc.lambda().size(), static_cast<std::size_t>(t.lambda.size()));
  for (std::size_t i = 0; i < cc.lambda().size(); ++i) EXPECT_EQ(cc.lambda()[i], t.lambda[static_cast<int>(i)]);
  EXPECT_EQ(cc.tuning_file(), "tuning.yaml");
  const std::pair<const char*, msg::Method> methods[] = {{"analytical", msg::Method::METHOD_ANALYTICAL},
                                                        {"manual", msg::Method::METHOD_MANUAL},
                                                        {"pso", msg::Method::METHOD_METAHEURISTIC},
                                                        {"gwo", msg::Method::METHOD_METAHEURISTIC}};
  for (const auto& [name, method] : methods) {
    cfg.tuning.method = name;
    EXPECT_EQ(loop::controller_config(cfg, 3, "x", 7, "").method(), method) << name;
  }
}
