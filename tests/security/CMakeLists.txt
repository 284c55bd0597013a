# DDS Security tests: real service processes and a probe participant, secure material made by
# deploy/security/init.sh into a temporary directory (never in the tree).
add_executable(tsmpc_sec_probe sec_probe.cpp)
target_link_libraries(tsmpc_sec_probe PRIVATE tsmpc_dds tsmpc_warnings)

add_executable(test_security test_security.cpp ${PROJECT_SOURCE_DIR}/tests/integration/process.cpp)
target_include_directories(test_security PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(test_security PRIVATE tsmpc_proc tsmpc_dds tsmpc_shm tsmpc_recording tsmpc_control GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_security PRIVATE
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_PROBE="$<TARGET_FILE:tsmpc_sec_probe>")
add_dependencies(test_security tsmpc_sec_probe tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder tsmpc-bridge)
gtest_discover_tests(test_security PROPERTIES TIMEOUT 300 RESOURCE_LOCK dds_processes LABELS security)
