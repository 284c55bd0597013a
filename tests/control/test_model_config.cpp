// The model in the system configuration: `model:` (a built-in model's name or a model file's path),
// the system file's `vehicle:` and `premises:` over it, and the loop's T-S model derived from it,
// held to the quad-tilt-wing's hand-written decomposition (eq. 23-27) as the independent oracle.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>

#include "control/config.hpp"
#include "control/ts_model.hpp"
#include "default_config.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
namespace fs = std::filesystem;
namespace qtw = tsmpc::qtw;
using tsmpc::test::Same;

namespace {

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string default_text() { return read(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml"); }

// The default file with its `model:` line replaced by `line` ("" drops it).
std::string with_model_line(const std::string& line) {
  return std::regex_replace(default_text(), std::regex("model: qtw[^\n]*\n"), line.empty() ? "" : line + "\n");
}

std::string error_of(const std::string& text, const std::string& dir = ".") {
  try {
    parse_system_config(text, "test.yaml", dir);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("tsmpc-model-config-" + std::to_string(::getpid()));
  TempDir() { fs::create_directories(path); }
  ~TempDir() { fs::remove_all(path); }
};

}  // namespace

TEST(ModelConfig, TheDefaultScenarioNamesTheBuiltInModelWhichIsTheModelFile) {
  const SystemConfig named = default_config();
  const SystemConfig unnamed = parse_system_config(with_model_line(""), "test.yaml");
  ASSERT_TRUE(named.model && unnamed.model);
  EXPECT_EQ(named.model->name(), "qtw");
  EXPECT_EQ(named.model->text(), read(TSMPC_SOURCE_DIR "/deploy/models/qtw.yaml")) << "embedded byte for byte";
  EXPECT_EQ(unnamed.model->sha256(), named.model->sha256());
  EXPECT_EQ(named.model->source(), kBuiltinModelSource);
}

TEST(ModelConfig, AModelFileIsReadRelativeToTheSystemFile) {
  TempDir t;
  fs::create_directories(t.path / "models");
  std::string model = read(TSMPC_SOURCE_DIR "/deploy/models/qtw.yaml");
  model = std::regex_replace(model, std::regex("Ixx: 0.03504"), "Ixx: 0.04");
  std::ofstream(t.path / "models" / "heavier.yaml") << model;
  std::ofstream(t.path / "system.yaml") << with_model_line("model: models/heavier.yaml");
  const SystemConfig c = load_system_config((t.path / "system.yaml").string());
  EXPECT_EQ(c.model->parameter("Ixx"), 0.04);
  EXPECT_EQ(c.model->source(), (t.path / "models" / "heavier.yaml").string());
  EXPECT_NE(error_of(with_model_line("model: models/missing.yaml"), t.path.string())
                .find("test.yaml: model: cannot open model file " + (t.path / "models" / "missing.yaml").string()),
            std::string::npos);
}

TEST(ModelConfig, RefusalsNameTheKey) {
  EXPECT_NE(error_of(with_model_line("model: qtv")).find("test.yaml: model: no built-in model 'qtv'"), std::string::npos);
  // The quadruple tank (4 states, 2 inputs, 2 outputs, 16 vertices) under the quad-tilt-wing's
  // system file: the first vector read is sized by the model, and refused with both sizes.
  const std::string tank = error_of(with_model_line("model: " TSMPC_SOURCE_DIR "/deploy/models/quadruple-tank.yaml"));
  EXPECT_NE(tank.find("test.yaml: scenario.x0: must have 4 entries (one per state of the model), got 6"), std::string::npos)
      << tank;
  EXPECT_NE(error_of(default_text() + "vehicle: {Ixy: 1}\n").find("test.yaml: vehicle.Ixy: unknown key: model 'qtw' has no "
                                                                   "parameter Ixy (Ixx, Iyy, Izz, k, l, lambda_tr)"),
            std::string::npos);
  EXPECT_NE(error_of(default_text() + "premises: {theta3: [-1, 1]}\n").find("test.yaml: premises.theta3: unknown key"),
            std::string::npos);
  EXPECT_NE(error_of(default_text() + "premises: {theta1: [1, -1]}\n").find("premises.theta1: lower bound must be < upper"),
            std::string::npos);
  EXPECT_NE(error_of(default_text() + "plant: {scale: {Izx: 2}}\n").find("test.yaml: plant.scale.Izx: unknown key"),
            std::string::npos);
}

// `vehicle:` and `premises:` replace the model's parameters and sectors: the vertex models and the
// memberships follow, equal to the hand-written decomposition of the same numbers.
TEST(ModelConfig, VehicleAndPremisesKeysGiveTheHandWrittenVerticesExactly) {
  const SystemConfig c =
      parse_system_config(default_text() + "vehicle: {Ixx: 0.07, Iyy: 0.04}\npremises: {theta1: [-2, 1.5], theta2: [-0.5, 0.8]}\n",
                          "test.yaml");
  qtw::VehicleParams v;
  v.Ixx = 0.07;
  v.Iyy = 0.04;
  const qtw::PremiseBounds b{{-2.0, -0.5}, {1.5, 0.8}};
  const auto hand = qtw::vertex_models(v, b);
  ASSERT_EQ(c.model->nv(), static_cast<int>(hand.size()));
  for (int j = 1; j <= c.model->nv(); ++j) {
    const LinearModel m = vertex_model(c, j);
    EXPECT_TRUE(Same(m.A, hand[j - 1].A)) << "OA" << j;
    EXPECT_TRUE(Same(m.B, hand[j - 1].B)) << "OA" << j;
    EXPECT_TRUE(Same(m.C, hand[j - 1].C)) << "OA" << j;
    const Eigen::VectorXd z = vertex_premises(c, j);
    const auto zh = qtw::vertex_premises(b, j - 1);
    ASSERT_EQ(z.size(), 2) << "OA" << j;
    EXPECT_EQ(z[0], zh[0]) << "OA" << j;
    EXPECT_EQ(z[1], zh[1]) << "OA" << j;
  }
  ASSERT_EQ(c.model->nx(), 6);
  const MembershipMap mu(*c.model);
  std::mt19937_64 g(4);
  std::uniform_real_distribution<double> U(-3.0, 3.0);
  for (int k = 0; k < 1000; ++k) {
    qtw::Vec6 x;
    for (int i = 0; i < c.model->nx(); ++i) x[i] = U(g);
    const qtw::Memberships want = qtw::memberships(b, x);
    const Memberships got = mu(x);
    ASSERT_EQ(got.mu.size(), 4);
    ASSERT_EQ(got.theta.size(), 2);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(got.mu[j], want.mu[static_cast<std::size_t>(j)]) << "at " << x.transpose();
    EXPECT_EQ(got.theta[0], want.theta[0]);
    EXPECT_EQ(got.theta[1], want.theta[1]);
    EXPECT_EQ(got.clamped[0], want.clamped[0]);
    EXPECT_EQ(got.clamped[1], want.clamped[1]);
    EXPECT_EQ(got.clamped.count(), static_cast<std::size_t>(want.clamped[0] + want.clamped[1]));
  }
}

TEST(ModelConfig, PlantParametersAndScaleNameTheModelsParameters) {
  const SystemConfig c =
      parse_system_config(default_text() + "plant: {parameters: {Izz: 0.06}, scale: {Ixx: 1.5, Izz: 2}}\n", "test.yaml");
  const auto values = c.plant.simulated(*c.model);
  ASSERT_EQ(values.size(), 2u);
  EXPECT_EQ(values[0], (std::pair<std::string, double>{"Ixx", 1.5 * 0.03504}));
  EXPECT_EQ(values[1], (std::pair<std::string, double>{"Izz", 2 * 0.06}));
  EXPECT_EQ(c.model->parameter("Izz"), 0.05504) << "the controllers' model stays nominal";
  EXPECT_NE(error_of(default_text() + "plant: {parameters: {Izz: 0.06}, vehicle: {Izz: 0.06}}\n")
                .find("plant.vehicle: say it in plant.parameters only"),
            std::string::npos);
}

// A copy of a system file elsewhere names its model file absolutely; a built-in model's name, an
// absolute path, the comments and every other line are kept.
TEST(ModelConfig, ACopyNamesItsModelFileAbsolutely) {
  const std::string text = "# a scenario\nmodel: ../models/quadruple-tank.yaml   # the tank\nscenario:\n  steps: 4\n";
  EXPECT_EQ(with_model_named_absolutely(text, "/srv/deploy/config"),
            "# a scenario\nmodel: /srv/deploy/models/quadruple-tank.yaml   # the tank\nscenario:\n  steps: 4\n");
  EXPECT_EQ(with_model_named_absolutely("model: \"plant.yaml\"\n", "/a/b"), "model: /a/b/plant.yaml\n");
  for (const std::string same : {std::string("model: qtw  # built in\nscenario: {}\n"), std::string("model: /abs/m.yaml\n"),
                                 std::string("scenario:\n  model: x/y.yaml\n"), std::string("steps: 3\n")})
    EXPECT_EQ(with_model_named_absolutely(same, "/a/b"), same);
  // The copy reads back with the same model from anywhere.
  std::ifstream f(TSMPC_SOURCE_DIR "/deploy/config/quadtank-nonmin-phase.yaml");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string copy = with_model_named_absolutely(ss.str(), TSMPC_SOURCE_DIR "/deploy/config");
  const SystemConfig a = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/quadtank-nonmin-phase.yaml");
  const SystemConfig b = parse_system_config(copy, "/tmp/elsewhere/copy.yaml", "/tmp/elsewhere");
  EXPECT_EQ(a.model->sha256(), b.model->sha256());
  EXPECT_EQ(b.model->nv(), 16);
}

// A system file's `parameters:` replaces model parameter values for the controllers, the
// estimator, the tuners and the plant; `vehicle:` is its older name; both at once are refused.
TEST(ModelConfig, ParametersReplaceTheModelsValuesUnderEitherName) {
  const SystemConfig p = parse_system_config(with_model_line("model: qtw\nparameters: {Ixx: 0.04}"), "test.yaml");
  const SystemConfig v = parse_system_config(with_model_line("model: qtw\nvehicle: {Ixx: 0.04}"), "test.yaml");
  EXPECT_EQ(p.model->parameter("Ixx"), 0.04);
  EXPECT_EQ(v.model->sha256(), p.model->sha256());
  EXPECT_EQ(v.model->parameter("Ixx"), 0.04);
  EXPECT_NE(error_of(with_model_line("model: qtw\nparameters: {Ixx: 0.04}\nvehicle: {Iyy: 0.04}"))
                .find("test.yaml: vehicle: say it in parameters: only (vehicle: is its older name)"),
            std::string::npos);
  EXPECT_NE(error_of(with_model_line("model: qtw\nparameters: {Ixz: 0.04}"))
                .find("parameters.Ixz: unknown key: model 'qtw' has no parameter Ixz"),
            std::string::npos);
}
