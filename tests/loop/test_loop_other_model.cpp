// The services' decisions on a model that is not the quad-tilt-wing: tests/models/duffing2.yaml, a
// Duffing oscillator with a nonlinear spring and damper (2 states, 1 input, 1 output, 2 premises,
// 4 vertices).
// The samples carry its sizes, the blend is control::blend's, the run's description names its
// channels, and the per-step paths allocate nothing for it either.
#include <gtest/gtest.h>

#include <tsmpc/dds/validate.hpp>

#include "allocation_counter.hpp"
#include "control/blend.hpp"
#include "control/config.hpp"
#include "control/mpc.hpp"
#include "fakes.hpp"
#include "loop/arrays.hpp"
#include "loop/blend_scheduler.hpp"
#include "loop/plant_model.hpp"
#include "loop/run_model.hpp"
#include "loop/worker_mpc.hpp"
#include "recording/run_config.hpp"

namespace loop = tsmpc::loop;
namespace msg = tsmpc::msg;
namespace control = tsmpc::control;
using tsmpc::test::AllocationCount;

namespace {

struct OtherModel : ::testing::Test {
  const control::SystemConfig cfg = control::load_system_config(TSMPC_SOURCE_DIR "/tests/models/duffing2-step.yaml");
  const tsmpc::dds::MessageSizes sizes = loop::message_sizes(*cfg.model);
};

TEST_F(OtherModel, ItsSizesAreTheSamplesSizes) {
  EXPECT_EQ(sizes, (tsmpc::dds::MessageSizes{.states = 2, .inputs = 1, .outputs = 1, .premises = 2, .vertices = 4}));
}

// The plant's states hold the model's 2 states, 1 input and 1 output; y = C x of the measured
// state (here q itself, exactly).
TEST_F(OtherModel, PlantStatesCarryTheModelsSizesAndItsOutputs) {
  std::vector<msg::PlantState> written;
  loop::PlantModel plant(cfg, "run-1", [&](const msg::PlantState& s) { written.push_back(s); });
  plant.publish(0);
  plant.apply(control::InputVec::Constant(1, 0.5));
  plant.publish(1);
  ASSERT_EQ(written.size(), 2u);
  for (const auto& s : written) {
    EXPECT_EQ(tsmpc::dds::invalid(s, sizes), std::nullopt);
    EXPECT_EQ(s.y(), std::vector<double>{s.x()[0]});
    EXPECT_EQ(s.y_des(), std::vector<double>{0.5});
  }
  EXPECT_EQ(written[0].x(), (std::vector<double>{0.1, 0.0}));
  EXPECT_EQ(written[1].u_prev(), std::vector<double>{0.5});
  EXPECT_NE(written[1].x(), written[0].x()) << "one Ts was integrated";
  // A state of the quad-tilt-wing's sizes is refused by this model's services.
  EXPECT_EQ(tsmpc::dds::invalid(written[0], loop::test::kQtwSizes), "x has 2 values, not the model's 6 states");
}

// Each vertex's worker answers with the model's one input; the blender weighs the four answers
// as control::blend does.
TEST_F(OtherModel, WorkersAnswerAndTheBlenderBlendsFourRegionsOfOneInput) {
  std::vector<msg::PlantState> states;
  loop::PlantModel plant(cfg, "run-1", [&](const msg::PlantState& s) { states.push_back(s); });
  plant.publish(0);
  loop::test::RecordingReporter rep;
  std::vector<msg::Command> commands;
  loop::BlendSettings bs;
  bs.regions = 4;
  bs.u0 = cfg.scenario.u_prev0;
  loop::BlendScheduler blender(bs, rep, [&](const msg::Command& c) { commands.push_back(c); });
  const control::MembershipMap memberships(*cfg.model);
  const control::Memberships mm = memberships(loop::to_vec<control::StateVec>(states[0].x()));
  msg::Membership m;
  m.run_id("run-1");
  m.step(0);
  loop::to_msg(m.theta(), mm.theta);
  loop::to_msg(m.mu(), mm.mu);
  ASSERT_EQ(tsmpc::dds::invalid(m, sizes), std::nullopt);
  const loop::test::FakeClock clock;
  blender.on_membership(m, clock.now());
  std::vector<control::InputVec> u_local;
  for (int j = 1; j <= 4; ++j) {
    control::LocalMpc mpc(control::make_local_problem(cfg, cfg.tuning.regions[static_cast<std::size_t>(j - 1)]), cfg.qp);
    mpc.activate();
    loop::WorkerMpc worker(mpc, static_cast<uint8_t>(j), "r" + std::to_string(j), 10);
    const msg::LocalControl& l = worker.answer(states[0], rep);
    ASSERT_EQ(tsmpc::dds::invalid(l, sizes), std::nullopt) << "region " << j;
    EXPECT_EQ(l.qp_status(), 0) << "region " << j;
    u_local.push_back(loop::to_vec<control::InputVec>(l.u()));
    blender.on_local(l, clock.now());
  }
  blender.blend_ready(clock.now());
  ASSERT_EQ(commands.size(), 1u);
  const auto b = control::blend(mm.mu, u_local, control::all_regions(4), cfg.scenario.u_prev0);
  EXPECT_EQ(commands[0].u(), std::vector<double>{b.u[0]});
  EXPECT_EQ(commands[0].regions_mask(), 0x0Fu);
  EXPECT_FALSE(commands[0].degraded());
  EXPECT_EQ(tsmpc::dds::invalid(commands[0], sizes), std::nullopt);
}

TEST_F(OtherModel, ThePlantAndAWorkerAllocateNothingPerStep) {
  uint32_t last = 0;
  loop::PlantModel plant(cfg, "run-20261221T000000Z-1234-56789", [&](const msg::PlantState& s) { last = s.step(); });
  plant.publish(0);
  const control::InputVec u = cfg.scenario.u_prev0;
  control::LocalMpc mpc(control::make_local_problem(cfg, cfg.tuning.regions[2]), cfg.qp);
  mpc.activate();
  loop::WorkerMpc worker(mpc, 3, "r3", 10);
  loop::test::RecordingReporter rep;
  std::vector<msg::PlantState> states;
  for (uint32_t k = 0; k < 40; ++k) states.push_back(loop::test::scenario_state(cfg, k, "run-20261221T000000Z-1234-56789"));
  (void)worker.answer(states[0], rep);  // the first solve sets up the warm start
  AllocationCount count;
  for (uint32_t k = 1; k < 40; ++k) {
    plant.apply(u);
    plant.publish(k);
    (void)worker.answer(states[k], rep);
  }
  EXPECT_EQ(count.stop(), 0);
  EXPECT_EQ(last, 39u);
  EXPECT_TRUE(rep.events.empty());
}

// RunInfo names the model's channels; a reader of the run rebuilds the model from the text the
// run's configuration carries.
TEST_F(OtherModel, TheRunDescribesItsModelAndReadersRebuildIt) {
  msg::RunInfo ri;
  loop::describe(*cfg.model, ri);
  EXPECT_EQ(ri.model(), "duffing2");
  ASSERT_EQ(ri.states().size(), 2u);
  EXPECT_EQ(ri.states()[1].name(), "w");
  EXPECT_EQ(ri.states()[1].unit(), "m/s");
  ASSERT_EQ(ri.inputs().size(), 1u);
  EXPECT_EQ(ri.inputs()[0].name(), "f");
  ASSERT_EQ(ri.outputs().size(), 1u);
  EXPECT_EQ(ri.outputs()[0].name(), "position");
  EXPECT_EQ(ri.premises(), 2u);
  EXPECT_EQ(ri.vertices(), 4u);

  tsmpc::recording::RunConfig rc;
  rc.model_name = "duffing2";
  rc.model_sha256 = cfg.model->sha256();
  rc.model_yaml = cfg.model->text();
  const auto m = loop::recorded_model(rc.to_json(), "run r");
  EXPECT_EQ(m->sha256(), cfg.model->sha256());
  EXPECT_EQ(loop::message_sizes(*m), sizes);
  EXPECT_EQ(loop::recorded_model("name: paper-step\n", "run old")->name(), "qtw") << "a run before model files";
  auto truncated = rc;
  truncated.model_yaml.reset();
  truncated.model_yaml_truncated = true;
  try {
    loop::recorded_model(truncated.to_json(), "run r");
    ADD_FAILURE() << "a run whose model text was left out was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("run r: its configuration left the model file's text out"), std::string::npos)
        << e.what();
  }
}

}  // namespace
