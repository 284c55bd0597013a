add_executable(test_control test_model.cpp test_prediction.cpp test_mpc.cpp test_closed_loop.cpp test_config.cpp
  test_simulated_plant.cpp test_robust_loop.cpp test_model_config.cpp test_other_model.cpp
  test_quadruple_tank.cpp)
# tsmpc_qtw_reference: the hand-written quad-tilt-wing, the oracle the model file's plant is held to.
target_link_libraries(test_control PRIVATE tsmpc_control tsmpc_qtw_reference GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_control PRIVATE
  TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}")
gtest_discover_tests(test_control)
