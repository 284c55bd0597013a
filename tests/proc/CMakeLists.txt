# Unit tests of common/proc on /bin/sh children: exit codes, signals, timeouts, environment,
# output capture, stubborn children, no zombie or stray process left.
add_executable(test_proc test_proc.cpp)
target_link_libraries(test_proc PRIVATE tsmpc_proc GTest::gtest_main Threads::Threads tsmpc_warnings)
gtest_discover_tests(test_proc PROPERTIES TIMEOUT 60)
