# The campaign report: statistics, verdict, writers, plots and `tsmpc-analyze campaign` (no processes
# besides the tool and gnuplot).
find_package(nlohmann_json REQUIRED)
find_package(SQLite3 REQUIRED)
add_executable(test_campaign_report test_campaign_report.cpp)
target_link_libraries(test_campaign_report PRIVATE tsmpc_campaign_report tsmpc_proc nlohmann_json::nlohmann_json
  tsmpc_test_campaign_schema1 GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_campaign_report PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_ANALYZE_EXE="$<TARGET_FILE:tsmpc-analyze>")
add_dependencies(test_campaign_report tsmpc-analyze)
gtest_discover_tests(test_campaign_report)
