# Live swap, hot standby and the deployment files: real processes over real DDS, one fixed
# domain id per test (90..93, below the integration tests' hashed range 100..230).
add_executable(test_swap test_swap.cpp ${CMAKE_CURRENT_SOURCE_DIR}/../integration/process.cpp)
target_include_directories(test_swap PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../integration)
target_link_libraries(test_swap PRIVATE tsmpc_proc tsmpc_dds tsmpc_shm tsmpc_recording tsmpc_control GTest::gtest_main tsmpc_warnings)
if(TARGET tsmpc_launch)
  target_link_libraries(test_swap PRIVATE tsmpc_launch)
  target_compile_definitions(test_swap PRIVATE TSMPC_LAUNCH_EXE="$<TARGET_FILE:tsmpc-launch>")
  add_dependencies(test_swap tsmpc-launch)
endif()
target_compile_definitions(test_swap PRIVATE
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_swap tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder tsmpcctl)
# RUN_SERIAL: the realtime failover test measures takeover times in periods.
gtest_discover_tests(test_swap DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE LABELS swap)
