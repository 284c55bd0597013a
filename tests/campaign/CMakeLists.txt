find_package(SQLite3 REQUIRED)
add_executable(test_campaign test_campaign.cpp)
target_link_libraries(test_campaign PRIVATE tsmpc_campaign tsmpc_proc tsmpc_test_campaign_schema1 GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_campaign PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_CAMPAIGN_EXE="$<TARGET_FILE:tsmpc-campaign>")
add_dependencies(test_campaign tsmpc-campaign)
gtest_discover_tests(test_campaign)
