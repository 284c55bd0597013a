// The command-line bounds (proc/cli.hpp): a refusal states the bound as a person writes it and
// the value given; numbers within the bound, and what is not a number, pass to CLI11's own checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "proc/cli.hpp"

namespace {

// The error CLI11 reports for `args`, "" when they parse.
std::string parse_error(const CLI::Validator& check, std::vector<std::string> args) {
  CLI::App app;
  double v = 0;
  app.add_option("--steps", v)->check(check);
  std::reverse(args.begin(), args.end());  // CLI11 takes them last first
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return e.what();
  }
  return "";
}

TEST(Cli, AtLeastStatesTheBoundAndTheValue) {
  EXPECT_EQ(parse_error(tsmpc::cli::at_least(1), {"--steps", "0"}), "--steps: must be >= 1, got 0");
  EXPECT_EQ(parse_error(tsmpc::cli::at_least(1), {"--steps", "-5"}), "--steps: must be >= 1, got -5");
  EXPECT_EQ(parse_error(tsmpc::cli::at_least(0.5), {"--steps", "0.25"}), "--steps: must be >= 0.5, got 0.25");
  EXPECT_EQ(parse_error(tsmpc::cli::at_least(1), {"--steps", "1"}), "");
  EXPECT_EQ(parse_error(tsmpc::cli::at_least(0), {"--steps", "0"}), "");
  EXPECT_NE(parse_error(tsmpc::cli::at_least(1), {"--steps", "ten"}), "") << "not a number: CLI11 refuses its type";
}

TEST(Cli, PositiveRefusesZeroAndBelow) {
  EXPECT_EQ(parse_error(tsmpc::cli::positive(), {"--steps", "0"}), "--steps: must be > 0, got 0");
  EXPECT_EQ(parse_error(tsmpc::cli::positive(), {"--steps", "-0.1"}), "--steps: must be > 0, got -0.1");
  EXPECT_EQ(parse_error(tsmpc::cli::positive(), {"--steps", "1e-9"}), "");
}

}  // namespace
