# Unit tests of common/proc on /bin/sh children: exit codes, signals, timeouts, environment,
# output capture, stubborn children, no zombie or stray process left; the exit codes' contract;
# output files written whole without replacing a device or a pipe.
add_executable(test_proc test_proc.cpp test_exit_code.cpp test_files.cpp test_cli.cpp)
target_link_libraries(test_proc PRIVATE tsmpc_proc GTest::gtest_main Threads::Threads tsmpc_warnings)
target_compile_definitions(test_proc PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_proc PROPERTIES TIMEOUT 60)
