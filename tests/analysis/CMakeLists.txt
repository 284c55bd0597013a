add_executable(test_analysis test_analysis.cpp)
target_link_libraries(test_analysis PRIVATE tsmpc_analysis tsmpc_tuning GTest::gtest_main tsmpc_warnings)
find_package(nlohmann_json REQUIRED)
target_link_libraries(test_analysis PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(test_analysis PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_ANALYZE_EXE="$<TARGET_FILE:tsmpc-analyze>")
add_dependencies(test_analysis tsmpc-analyze)
gtest_discover_tests(test_analysis)
