# Benchmarks: executables that print medians, p99 and ratios; never run as tests.
add_executable(qp_bench qp_bench.cpp)
target_link_libraries(qp_bench PRIVATE tsmpc_control tsmpc_warnings)
target_compile_definitions(qp_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
