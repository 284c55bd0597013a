// Configuration loading: the shipped file, and bad files rejected with the key named.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>

#include "control/config.hpp"

using namespace tsmpc::control;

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
  EXPECT_EQ(c.scenario.reference_at(0), Vec3(0.6, 0.5, 1.0));
  EXPECT_EQ(c.bounds.u_max, Vec3(0.1, 0.1, 0.05));
  EXPECT_EQ(c.bounds.du_max, Vec3(0.02, 0.02, 0.01));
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
  const TuningSet back = load_tuning_file(path);
  EXPECT_EQ(back.method, "test");
  EXPECT_EQ(back.regions[2].lambda, t.regions[2].lambda);  // bit-exact
  EXPECT_THROW(load_tuning_file((dir / "missing.yaml").string()), ConfigError);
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
