# Unit tests of the services' decisions (common/loop): fake clocks, no processes, no DDS.
file(GLOB TSMPC_LOOP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_loop ${TSMPC_LOOP_TESTS})
# tsmpc_test_alloc: test_no_allocation.cpp counts the per-step paths' heap allocations;
# tsmpc_recorder: test_recorder.cpp.
target_link_libraries(test_loop PRIVATE tsmpc_loop tsmpc_recorder tsmpc_test_alloc GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_loop PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_loop)
