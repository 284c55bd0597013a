# End-to-end test of tsmpc-reproduce on a shortened budget (real tuners, real distributed runs).
add_executable(test_reproduce test_reproduce.cpp)
target_link_libraries(test_reproduce PRIVATE tsmpc_proc tsmpc_recording tsmpc_analysis tsmpc_metrics GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_reproduce PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}"
  TSMPC_REPRODUCE_EXE="$<TARGET_FILE:tsmpc-reproduce>")
add_dependencies(test_reproduce tsmpc-reproduce)
gtest_discover_tests(test_reproduce PROPERTIES TIMEOUT 240 RESOURCE_LOCK dds_processes)
# The report's conclusions alone: branches chosen by the numbers (no processes).
add_executable(test_conclusions test_conclusions.cpp)
target_link_libraries(test_conclusions PRIVATE tsmpc_reproduce_conclusions GTest::gtest_main tsmpc_warnings)
gtest_discover_tests(test_conclusions TEST_PREFIX Reproduce.)
