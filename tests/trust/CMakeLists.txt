# Trust on the wire (docs/security.md): closed by default, foreign writers never obeyed. Real
# service processes, and a foreign participant built from our IDL with Fast DDS's own API only.
add_executable(tsmpc_foreign foreign_participant.cpp)
target_link_libraries(tsmpc_foreign PRIVATE tsmpc_idl tsmpc_warnings)

add_executable(test_trust test_trust.cpp ${PROJECT_SOURCE_DIR}/tests/integration/process.cpp)
target_include_directories(test_trust PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(test_trust PRIVATE tsmpc_proc tsmpc_dds tsmpc_shm tsmpc_recording tsmpc_analysis tsmpc_control GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_trust PRIVATE
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_FOREIGN="$<TARGET_FILE:tsmpc_foreign>")
add_dependencies(test_trust tsmpc_foreign tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder
  tsmpc-sim)
gtest_discover_tests(test_trust PROPERTIES TIMEOUT 240 RESOURCE_LOCK dds_processes LABELS trust)
