add_executable(test_dds test_dds.cpp)
target_link_libraries(test_dds PRIVATE tsmpc_dds tsmpc_shm GTest::gtest_main tsmpc_warnings)
gtest_discover_tests(test_dds)
