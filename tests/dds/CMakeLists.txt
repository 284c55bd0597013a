add_executable(test_dds test_dds.cpp test_parts.cpp test_loop_batch.cpp)
target_link_libraries(test_dds PRIVATE tsmpc_dds tsmpc_shm tsmpc_proc GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_dds PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TSMPC_FOREIGN="$<TARGET_FILE:tsmpc_foreign>")
add_dependencies(test_dds tsmpc_foreign)
gtest_discover_tests(test_dds PROPERTIES LABELS dds)
