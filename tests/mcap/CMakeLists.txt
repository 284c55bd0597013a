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

# tsmpc-replay over real DDS, next to a live deployment: processes, a domain of the test's own.
add_executable(test_replay test_replay.cpp ${PROJECT_SOURCE_DIR}/tests/integration/process.cpp)
target_include_directories(test_replay PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(test_replay PRIVATE tsmpc_deploy tsmpc_mcap tsmpc_analysis tsmpc_proc tsmpc_shm nlohmann_json::nlohmann_json
  GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_replay PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}")
add_dependencies(test_replay tsmpc-replay tsmpcctl tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
gtest_discover_tests(test_replay PROPERTIES TIMEOUT 240 RESOURCE_LOCK dds_processes LABELS replay)
