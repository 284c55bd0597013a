# The model library against independent computations: muParser's functions against <cmath>, the
# quad-tilt-wing's model file against the hand-written model of tests/support/qtw_reference
# (tsmpc_qtw_reference), the quadruple tank against its equations, and every refusal by the key it
# names. tsmpc_test_alloc: the evaluations are counted for heap allocations.
add_executable(test_model test_expression.cpp test_model_file.cpp test_refusals.cpp)
target_link_libraries(test_model PRIVATE tsmpc_model tsmpc_qtw_reference tsmpc_test_alloc GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_model PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_model)
