// The exit codes (common/proc/exit_code.hpp) are a contract with scripts and with
// docs/operations.md "Exit codes": the values stay, and the documented table lists exactly them.
#include "proc/exit_code.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>

using tsmpc::ExitCode;

TEST(ExitCode, ValuesAreTheContract) {
  EXPECT_EQ(to_int(ExitCode::ok), 0);
  EXPECT_EQ(to_int(ExitCode::failure), 1);
  EXPECT_EQ(to_int(ExitCode::bad_input), 2);
  EXPECT_EQ(to_int(ExitCode::startup_timeout), 3);
  EXPECT_EQ(to_int(ExitCode::run_fault), 4);
  EXPECT_EQ(to_int(ExitCode::no_data), 5);
  EXPECT_EQ(to_int(ExitCode::output_failed), 6);
  EXPECT_EQ(to_int(ExitCode::interrupted), 130);
}

TEST(ExitCode, ParseErrorsOfCli11AreBadInput) {
  EXPECT_EQ(tsmpc::cli_exit(0), 0);  // --help
  for (int cli11 : {100, 105, 106, 109, 115}) EXPECT_EQ(tsmpc::cli_exit(cli11), 2) << cli11;
}

TEST(ExitCode, OperationsDocListsEveryCode) {
  std::ifstream f(std::string(TSMPC_SOURCE_DIR) + "/docs/operations.md");
  ASSERT_TRUE(f) << "docs/operations.md";
  std::stringstream text;
  text << f.rdbuf();
  const std::string doc = text.str();
  const auto at = doc.find("\n## Exit codes\n");
  ASSERT_NE(at, std::string::npos) << "no section \"Exit codes\"";
  const std::string section = doc.substr(at, doc.find("\n## ", at + 1) - at);
  std::map<std::string, int> listed;
  const std::regex row(R"(\n\| (\d+) \| `([a-z_]+)` \|)");
  for (auto it = std::sregex_iterator(section.begin(), section.end(), row); it != std::sregex_iterator(); ++it)
    listed[(*it)[2].str()] = std::stoi((*it)[1].str());
  const std::map<std::string, int> enumerated{
      {"ok", to_int(ExitCode::ok)},
      {"failure", to_int(ExitCode::failure)},
      {"bad_input", to_int(ExitCode::bad_input)},
      {"startup_timeout", to_int(ExitCode::startup_timeout)},
      {"run_fault", to_int(ExitCode::run_fault)},
      {"no_data", to_int(ExitCode::no_data)},
      {"output_failed", to_int(ExitCode::output_failed)},
      {"interrupted", to_int(ExitCode::interrupted)},
  };
  EXPECT_EQ(listed, enumerated);
}
