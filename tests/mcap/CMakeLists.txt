# MCAP export read back by an independent reader (node, tests/node's pinned @mcap/core and
# @foxglove/omgidl-serialization: scripts/install-deps.sh --test-tools).
find_package(nlohmann_json REQUIRED)
add_executable(test_mcap test_mcap.cpp)
target_link_libraries(test_mcap PRIVATE tsmpc_mcap tsmpc_analysis tsmpc_proc nlohmann_json::nlohmann_json
  GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_mcap PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_ANALYZE_EXE="$<TARGET_FILE:tsmpc-analyze>")
add_dependencies(test_mcap tsmpc-analyze)
gtest_discover_tests(test_mcap)
