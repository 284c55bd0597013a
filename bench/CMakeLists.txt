# Benchmarks: executables that print medians, p99 and ratios; never run as tests.
add_executable(qp_bench qp_bench.cpp)
target_link_libraries(qp_bench PRIVATE tsmpc_control tsmpc_warnings)
target_compile_definitions(qp_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# ---- tuning_bench (owner: tuning; common/tuning) -------------------------------------------
# Analytical tuner (4 regions) vs the PSO baseline at its default budget, same run.
add_executable(tuning_bench tuning_bench.cpp)
target_link_libraries(tuning_bench PRIVATE tsmpc_tuning tsmpc_metrics tsmpc_warnings)
target_compile_definitions(tuning_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# ---- end tuning_bench ------------------------------------------------------------------------
