add_executable(test_tuning test_tuning.cpp test_certify.cpp test_membership_grid.cpp)
# tsmpc_qtw_reference: ../control/default_config.hpp names the hand-written quad-tilt-wing's constants.
target_link_libraries(test_tuning PRIVATE tsmpc_tuning tsmpc_qtw_reference GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_tuning PRIVATE TSMPC_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/deploy/config/paper-step.yaml"
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_tuning)
# The CLI tests run the real tsmpc-tune binary.
add_dependencies(test_tuning tsmpc-tune tsmpc-sim)
target_compile_definitions(test_tuning PRIVATE TSMPC_TUNE_EXE="$<TARGET_FILE:tsmpc-tune>"
  TSMPC_SIM_EXE="$<TARGET_FILE:tsmpc-sim>")
