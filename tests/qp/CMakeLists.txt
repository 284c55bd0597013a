add_executable(test_qp test_dense_qp.cpp)
# tsmpc_test_alloc: the no-allocation test counts the solver's heap allocations.
target_link_libraries(test_qp PRIVATE tsmpc_qp tsmpc_test_alloc GTest::gtest_main tsmpc_warnings)
gtest_discover_tests(test_qp)
