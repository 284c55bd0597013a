add_executable(test_qp test_dense_qp.cpp)
target_link_libraries(test_qp PRIVATE tsmpc_qp GTest::gtest_main tsmpc_warnings)
# Eigen allocates through malloc, not operator new, so the no-allocation test also intercepts
# malloc/calloc/realloc calls from the statically linked solver (GNU ld --wrap).
target_link_options(test_qp PRIVATE "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc")
gtest_discover_tests(test_qp)
