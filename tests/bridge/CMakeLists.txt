# The bridge (services/bridge, common/view): its protocol and client queues in-process, then the
# real bridge against real deployments, an independent Foxglove client (tests/node's pinned npm
# packages) and headless Chromium loading the built-in page.
# test_bridge_protocol: common/view without network or DDS (the protocol, the client queues, the
# send batching, the end-of-run closing and the channel table), fake server and clock.
find_package(nlohmann_json REQUIRED)
add_executable(test_bridge_protocol test_protocol.cpp test_flusher.cpp test_closing.cpp test_site.cpp)
target_link_libraries(test_bridge_protocol PRIVATE tsmpc_view nlohmann_json::nlohmann_json GTest::gtest_main
                      tsmpc_warnings)
gtest_discover_tests(test_bridge_protocol)

add_executable(test_bridge test_bridge.cpp ${PROJECT_SOURCE_DIR}/tests/integration/process.cpp)
target_include_directories(test_bridge PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(test_bridge PRIVATE tsmpc_proc tsmpc_dds tsmpc_shm tsmpc_recording tsmpc_control nlohmann_json::nlohmann_json
                      GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_bridge PRIVATE
  TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_FOREIGN="$<TARGET_FILE:tsmpc_foreign>")
add_dependencies(test_bridge tsmpc-bridge tsmpc-replay tsmpc_foreign tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender
  tsmpc-recorder)
gtest_discover_tests(test_bridge PROPERTIES TIMEOUT 240 RESOURCE_LOCK dds_processes LABELS bridge)
