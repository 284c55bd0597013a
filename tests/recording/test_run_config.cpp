// recording::RunConfig: the run configuration JSON (RunInfo.config_json), written by the plant and
// the in-process recorder, read by the analysis.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "recording/run_config.hpp"

using tsmpc::recording::kRunInfoConfigJsonLimit;
using tsmpc::recording::RunConfig;

namespace {

RunConfig sample(std::string yaml) {
  return RunConfig{.system_file = "/opt/tsmpc/deploy/config/paper-step.yaml",
                   .mode = "realtime",
                   .steps = 300,
                   .ts = 0.01,
                   .period = 0.01,
                   .tuning_method = "pso",
                   .system_yaml = std::move(yaml)};
}

void expect_same(const RunConfig& a, const RunConfig& b) {
  EXPECT_EQ(a.system_file, b.system_file);
  EXPECT_EQ(a.mode, b.mode);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.ts, b.ts);
  EXPECT_EQ(a.period, b.period);
  EXPECT_EQ(a.tuning_method, b.tuning_method);
  EXPECT_EQ(a.system_yaml, b.system_yaml);
  EXPECT_EQ(a.system_yaml_truncated, b.system_yaml_truncated);
  EXPECT_EQ(a.model_name, b.model_name);
  EXPECT_EQ(a.model_sha256, b.model_sha256);
  EXPECT_EQ(a.model_yaml, b.model_yaml);
  EXPECT_EQ(a.model_yaml_truncated, b.model_yaml_truncated);
}

}  // namespace

TEST(RecordingRunConfig, RoundTripKeepsEveryMember) {
  const RunConfig c = sample("scenario:\n  name: \"step\" # a, b\n  Ts: 0.01\n");
  const auto back = RunConfig::from_json(c.to_json(kRunInfoConfigJsonLimit));
  ASSERT_TRUE(back);
  expect_same(*back, c);
  EXPECT_FALSE(back->system_yaml_truncated);
}

TEST(RecordingRunConfig, WritesThePlantsMemberNames) {
  const auto j = nlohmann::json::parse(sample("x: 1\n").to_json());
  EXPECT_EQ(j, nlohmann::json::parse(R"({"system_file": "/opt/tsmpc/deploy/config/paper-step.yaml",
      "mode": "realtime", "steps": 300, "ts": 0.01, "period": 0.01, "tuning_method": "pso",
      "system_yaml": "x: 1\n"})"));
}

TEST(RecordingRunConfig, YamlThatDoesNotFitIsLeftOutAndFlagged) {
  const RunConfig fits = sample(std::string(kRunInfoConfigJsonLimit - 400, 'y'));
  const std::string fits_json = fits.to_json(kRunInfoConfigJsonLimit);
  EXPECT_LE(fits_json.size(), kRunInfoConfigJsonLimit);
  EXPECT_FALSE(RunConfig::from_json(fits_json)->system_yaml_truncated);

  const RunConfig big = sample(std::string(kRunInfoConfigJsonLimit, 'y'));
  const std::string s = big.to_json(kRunInfoConfigJsonLimit);
  EXPECT_LE(s.size(), kRunInfoConfigJsonLimit);
  const auto back = RunConfig::from_json(s);
  ASSERT_TRUE(back);
  EXPECT_TRUE(back->system_yaml_truncated);
  EXPECT_FALSE(back->system_yaml);
  RunConfig want = big;
  want.system_yaml.reset();
  want.system_yaml_truncated = true;
  expect_same(*back, want);
  // Without a limit (in-process recordings) nothing is left out.
  const auto whole = RunConfig::from_json(big.to_json());
  ASSERT_TRUE(whole);
  EXPECT_EQ(whole->system_yaml, big.system_yaml);
  EXPECT_FALSE(whole->system_yaml_truncated);
}

TEST(RecordingRunConfig, LimitCountsTheEscapedText) {
  // Quotes take twice their bytes once escaped: over the limit though the YAML itself is not.
  const std::size_t quotes = kRunInfoConfigJsonLimit / 2 - 500;
  const RunConfig c = sample(std::string(quotes, '"') + std::string(1500, 'y'));
  ASSERT_LT(quotes + 1500, kRunInfoConfigJsonLimit);
  EXPECT_TRUE(RunConfig::from_json(c.to_json(kRunInfoConfigJsonLimit))->system_yaml_truncated);
}

TEST(RecordingRunConfig, ReaderToleratesOtherShapes) {
  EXPECT_FALSE(RunConfig::from_json("vehicle:\n  mass: 1\n"));  // bare YAML of older runs
  EXPECT_FALSE(RunConfig::from_json("[1, 2]"));
  EXPECT_FALSE(RunConfig::from_json(""));
  const auto partial = RunConfig::from_json(R"({"steps": 2.5, "ts": "0.1", "system_yaml": 3, "mode": "lockstep"})");
  ASSERT_TRUE(partial);
  EXPECT_FALSE(partial->steps);
  EXPECT_FALSE(partial->ts);
  EXPECT_FALSE(partial->period);
  EXPECT_FALSE(partial->system_yaml);
  EXPECT_FALSE(partial->system_yaml_truncated);
  EXPECT_EQ(partial->mode, "lockstep");
  EXPECT_EQ(partial->system_file, "");
}

// The model the run flew: its name and SHA-256 always, its text while it fits; over the limit the
// model's text goes first, then the system file's.
TEST(RecordingRunConfig, ModelTextGoesFirstWhenTheLimitIsReached) {
  RunConfig c = sample("x: 1\n");
  c.model_name = "qtw";
  c.model_sha256 = std::string(64, 'a');
  c.model_yaml = "name: qtw\n";
  const auto back = RunConfig::from_json(c.to_json(kRunInfoConfigJsonLimit));
  ASSERT_TRUE(back);
  expect_same(*back, c);

  c.model_yaml = std::string(kRunInfoConfigJsonLimit - 600, 'm');
  c.system_yaml = std::string(400, 'y');
  const auto cut = RunConfig::from_json(c.to_json(kRunInfoConfigJsonLimit));
  ASSERT_TRUE(cut);
  EXPECT_FALSE(cut->model_yaml);
  EXPECT_TRUE(cut->model_yaml_truncated);
  EXPECT_EQ(cut->system_yaml, c.system_yaml) << "the system file's text still fits";
  EXPECT_EQ(cut->model_sha256, c.model_sha256);

  c.system_yaml = std::string(kRunInfoConfigJsonLimit, 'y');
  const auto both = RunConfig::from_json(c.to_json(kRunInfoConfigJsonLimit));
  EXPECT_TRUE(both->model_yaml_truncated);
  EXPECT_TRUE(both->system_yaml_truncated);
}
