# Integration tests: the real service processes over real DDS, one domain id per test.
add_executable(test_integration test_system.cpp process.cpp)
target_link_libraries(test_integration PRIVATE tsmpc_proc tsmpc_dds tsmpc_shm tsmpc_recording tsmpc_control GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_integration PRIVATE
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_integration tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
if(TARGET tsmpc-sim)
  add_dependencies(test_integration tsmpc-sim)
endif()
gtest_discover_tests(test_integration PROPERTIES TIMEOUT 180 RESOURCE_LOCK dds_processes LABELS system)
