# Across hosts: network namespaces + veth (needs root and `ip netns`; skipped otherwise).
add_executable(test_multihost test_multihost.cpp ${PROJECT_SOURCE_DIR}/tests/integration/process.cpp)
target_include_directories(test_multihost PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(test_multihost PRIVATE tsmpc_deploy tsmpc_proc tsmpc_shm tsmpc_recording tsmpc_analysis tsmpc_netimpair GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_multihost PRIVATE
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_multihost tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
if(TARGET tsmpc-impair)
  add_dependencies(test_multihost tsmpc-impair)
endif()
gtest_discover_tests(test_multihost PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE LABELS multihost)
