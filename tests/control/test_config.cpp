// Configuration loading: the shipped file, and bad files rejected with the key named.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>

#include "control/config.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
using tsmpc::test::Same;
using tsmpc::test::vec;

namespace {
std::string read_default() {
  std::ifstream f(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  return std::string(std::istreambuf_iterator<char>(f), {});
}
// Replace the first match of `re` in the default file.
std::string edit(const std::string& re, const std::string& with) {
  return std::regex_replace(read_default(), std::regex(re), with, std::regex_constants::format_first_only);
}
void expect_rejected(const std::string& text, const std::string& key) {
  try {
    parse_system_config(text, "test.yaml");
    ADD_FAILURE() << "accepted a bad config, expected an error naming " << key;
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(Config, ShippedDefaultMatchesTheReferenceScenario) {
  const SystemConfig c = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  EXPECT_DOUBLE_EQ(c.scenario.Ts, 0.1);
  EXPECT_EQ(c.scenario.steps, 100);
  EXPECT_TRUE(Same(c.scenario.reference_at(0), vec({0.6, 0.5, 1.0})));
  EXPECT_TRUE(Same(c.bounds.u_max, vec({0.1, 0.1, 0.05})));
  EXPECT_TRUE(Same(c.bounds.du_max, vec({0.02, 0.02, 0.01})));
  ASSERT_EQ(c.tuning.regions.size(), 4u);
  EXPECT_DOUBLE_EQ(c.model->parameter("Iyy"), 0.02011);
  for (const auto& r : c.tuning.regions) {
    EXPECT_EQ(r.nc, 5);
    EXPECT_EQ(r.np, 29);
    EXPECT_EQ(r.lambda.size(), 15);
  }
}

TEST(Config, RejectsBadInputNamingTheKey) {
  expect_rejected(edit("  Ts: 0.1\n", ""), "scenario.Ts");                       // missing key
  expect_rejected(edit("Ts: 0.1", "Ts: fast"), "scenario.Ts");                   // wrong type
  expect_rejected(edit("Ts: 0.1", "Ts: 0"), "scenario.Ts");                      // non-positive
  expect_rejected(edit("Ts: 0.1", "Ts: -0.1"), "scenario.Ts");
  expect_rejected(edit("Ts: 0.1", "Ts: .nan"), "scenario.Ts");                   // NaN
  expect_rejected(edit("np: 29", "np: 5"), "np");                                // Nc >= Np
  expect_rejected(read_default() + "vehicle: {Ixx: .nan}\n", "vehicle.Ixx");
  expect_rejected(edit("u_max: \\[0.1", "u_max: [-0.2"), "u_min/u_max");
  expect_rejected(edit("steps: 100", "steps: 1.5"), "scenario.steps");
  expect_rejected(edit("lambda: \\[1.0, 1.0, 1.0\\]", "lambda: [1.0, 1.0]"), "lambda");
  expect_rejected(edit("integrator:", "integratr:"), "integratr");               // unknown key
  expect_rejected("scenario: [1, 2", "malformed YAML");
}

// Every vector of a system file is sized by its model (here the quad-tilt-wing's 6 states, 3 inputs
// and 3 outputs): a wrong size is refused with the key, the size the model needs and the size given.
TEST(Config, VectorsOfTheWrongSizeNameTheKeyAndBothSizes) {
  const auto error_of = [](const std::string& text) -> std::string {
    try {
      parse_system_config(text, "test.yaml");
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "(accepted)";
  };
  const auto expect_message = [&](const std::string& text, const std::string& message) {
    const std::string e = error_of(text);
    EXPECT_NE(e.find("test.yaml: " + message), std::string::npos) << e;
  };
  expect_message(edit("x0: \\[0, 0, 0, 0, 0, 0\\]", "x0: [0, 0, 0, 0, 0]"),
                 "scenario.x0: must have 6 entries (one per state of the model), got 5");
  expect_message(edit("u_prev0: \\[0, 0, 0\\]", "u_prev0: [0, 0]"),
                 "scenario.u_prev0: must have 3 entries (one per input of the model), got 2");
  expect_message(edit("y_des: \\[0.6, 0.5, 1.0\\]", "y_des: [0.6, 0.5, 1.0, 0.0]"),
                 "scenario.references[0].y_des: must have 3 entries (one per output of the model), got 4");
  expect_message(edit("u_min: \\[-0.1, -0.1, -0.05\\]", "u_min: [-0.1, -0.1]"),
                 "constraints.u_min: must have 3 entries (one per input of the model), got 2");
  expect_message(edit("du_max: \\[0.02, 0.02, 0.01\\]", "du_max: [0.02, 0.02, 0.01, 0.01]"),
                 "constraints.du_max: must have 3 entries (one per input of the model), got 4");
  expect_message(edit("x_max: \\[", "x_max: [1, "), "constraints.x_max: must have 6 entries (one per state of the model), got 7");
  expect_message(read_default() + "disturbances:\n  - {kind: step, t: 1, torque: [0, 0]}\n",
                 "disturbances[0].torque: must have 3 entries (one per input of the model), got 2");
  expect_message(read_default() + "sensors: {bias: [0, 0, 0, 0, 0, 0, 0]}\n",
                 "sensors.bias: must have 6 entries (one per state of the model), got 7");
  // u_min .. du_max are required; without x_min/x_max the states are unbounded, one entry per state.
  expect_message(edit("  u_max: \\[0.1, 0.1, 0.05\\]\n", ""), "constraints.u_max: missing required key");
  const SystemConfig open = parse_system_config(
      std::regex_replace(read_default(), std::regex("  x_(min|max): [^\n]*\n"), ""), "test.yaml");
  ASSERT_EQ(open.bounds.x_min.size(), 6);
  ASSERT_EQ(open.bounds.x_max.size(), 6);
  EXPECT_TRUE((open.bounds.x_min.array() == -std::numeric_limits<double>::infinity()).all());
  EXPECT_TRUE((open.bounds.x_max.array() == std::numeric_limits<double>::infinity()).all());
}

// A tuning file is checked against the model: one region per vertex, n_in * Nc (or n_in) weights.
TEST(Config, TuningFileOfTheWrongShapeNamesBothCounts) {
  const SystemConfig c = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc-cfg-regions-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "t.yaml").string();
  const auto error_of = [&](const std::string& text) -> std::string {
    std::ofstream(path) << text;
    try {
      load_tuning_file(path, *c.model);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "(accepted)";
  };
  const std::string r = "  - {region: 1, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}\n";
  const std::string three = "method: manual\nregions:\n" + r + std::regex_replace(r, std::regex("region: 1"), "region: 2") +
                            std::regex_replace(r, std::regex("region: 1"), "region: 3");
  std::string e = error_of(three);
  EXPECT_NE(e.find(path + ": regions: must be a list of 4 regions (one per vertex of model 'qtw'), got 3"), std::string::npos)
      << e;
  e = error_of(three + std::regex_replace(r, std::regex("region: 1"), "region: 4") +
               std::regex_replace(r, std::regex("region: 1"), "region: 5"));
  EXPECT_NE(e.find(path + ": regions: must be a list of 4 regions (one per vertex of model 'qtw'), got 5"), std::string::npos)
      << e;
  e = error_of(three + std::regex_replace(r, std::regex("region: 1, (.*)\\[1.0, 1.0, 1.0\\]"), "region: 4, $1[1.0, 1.0]"));
  EXPECT_NE(e.find("regions[3].lambda: must have n_in*Nc = 15 (or n_in = 3) values for model 'qtw', got 2"),
            std::string::npos)
      << e;
  // The same through a system file's tuning section.
  e.clear();
  try {
    parse_system_config(std::regex_replace(read_default(), std::regex("    - \\{region: 4[^\n]*\n"), ""), "test.yaml");
  } catch (const ConfigError& err) {
    e = err.what();
  }
  EXPECT_NE(e.find("test.yaml: tuning.regions: must be a list of 4 regions (one per vertex of model 'qtw'), got 3"),
            std::string::npos)
      << e;
  EXPECT_EQ(error_of(three + std::regex_replace(r, std::regex("region: 1"), "region: 4")), "(accepted)");
  std::filesystem::remove_all(dir);
}

TEST(Config, TuningFileRoundTripIsAtomicAndExact) {
  const SystemConfig c = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  TuningSet t = c.tuning;
  t.method = "test";
  t.regions[2].lambda[3] = 0.123456789012345678;
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc-cfg-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "t.yaml").string();
  YAML::Node extra;
  extra["diagnostics"]["note"] = "x";
  write_tuning_file(path, t, extra);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  const TuningSet back = load_tuning_file(path, *c.model);
  EXPECT_EQ(back.method, "test");
  ASSERT_EQ(back.regions.size(), 4u);
  EXPECT_TRUE(Same(back.regions[2].lambda, t.regions[2].lambda));  // bit-exact
  EXPECT_THROW(load_tuning_file((dir / "missing.yaml").string(), *c.model), ConfigError);
  std::filesystem::remove_all(dir);
}

TEST(Config, SimCommandFailsCleanlyOnBadConfig) {
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc-sim-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto bad = dir / "bad.yaml", out = dir / "out.csv";
  std::ofstream(bad) << edit("Ts: 0.1", "Ts: -1");
  const std::string cmd = std::string(TSMPC_BIN_DIR "/tsmpc-sim --config ") + bad.string() + " --out " + out.string() +
                          " 2>" + (dir / "err.txt").string();
  const int rc = std::system(cmd.c_str());
  EXPECT_NE(rc, 0);
  EXPECT_FALSE(std::filesystem::exists(out));
  std::ifstream e(dir / "err.txt");
  const std::string err((std::istreambuf_iterator<char>(e)), {});
  EXPECT_NE(err.find("scenario.Ts"), std::string::npos) << err;
  // And the good one writes every sample with the documented columns.
  const std::string ok = std::string(TSMPC_BIN_DIR "/tsmpc-sim -q --config " TSMPC_SOURCE_DIR
                                     "/deploy/config/paper-step.yaml --out ") + out.string();
  ASSERT_EQ(std::system(ok.c_str()), 0);
  std::ifstream csv(out);
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("step,t,phi,phi_dot,theta,theta_dot,psi,psi_dot,u1,u2,u3,mu1,mu2,mu3,mu4,ydes1,ydes2,ydes3", 0), 0u);
  int rows = 0;
  for (std::string l; std::getline(csv, l);) ++rows;
  EXPECT_EQ(rows, 100);
  std::filesystem::remove_all(dir);
}
