# Benchmarks: executables that print medians, p99 and ratios; never run as tests.
add_executable(qp_bench qp_bench.cpp)
target_link_libraries(qp_bench PRIVATE tsmpc_control tsmpc_warnings)
target_compile_definitions(qp_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# A model file's plant (deploy/models/qtw.yaml) against the hand-written one: rhs, CVODE sample,
# and what the difference costs a closed-loop step, same run. The hand-written quad-tilt-wing is
# tests/support's tsmpc_qtw_reference, defined there also when the tests are not built.
if(NOT TARGET tsmpc_qtw_reference)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/support ${CMAKE_BINARY_DIR}/qtw_reference)
endif()
add_executable(model_bench model_bench.cpp)
target_link_libraries(model_bench PRIVATE tsmpc_control tsmpc_model tsmpc_metrics tsmpc_qtw_reference tsmpc_warnings)
target_compile_definitions(model_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# ---- tuning_bench (owner: tuning; common/tuning) -------------------------------------------
# Analytical tuner (4 regions) vs the PSO baseline at its default budget, same run.
add_executable(tuning_bench tuning_bench.cpp)
target_link_libraries(tuning_bench PRIVATE tsmpc_tuning tsmpc_metrics tsmpc_warnings)
target_compile_definitions(tuning_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# ---- end tuning_bench ------------------------------------------------------------------------

# ---- dds_bench (owner: dds; services + common/dds) -----------------------------------------
# The 8 real processes (lockstep, domain 232) vs run_closed_loop of the same scenario, same run:
# steps/s, ratio, per-hop latency from SampleInfo source/reception timestamps.
add_executable(dds_bench dds_bench.cpp)
target_link_libraries(dds_bench PRIVATE tsmpc_proc tsmpc_dds tsmpc_control tsmpc_warnings)
target_compile_definitions(dds_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(dds_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${TSMPC_RUNTIME_DIR})
add_dependencies(dds_bench tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
# ---- end dds_bench ---------------------------------------------------------------------------

# ---- pingpong (owner: dds) -------------------------------------------------------------------
# The middleware floor: two processes ping-ponging a PlantState with the loop's QoS and dispatch;
# CPU and context switches per delivery, against which dds_bench's cost per delivery is read.
add_executable(pingpong pingpong.cpp)
target_link_libraries(pingpong PRIVATE tsmpc_proc tsmpc_dds tsmpc_warnings)
set_target_properties(pingpong PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${TSMPC_RUNTIME_DIR})
# ---- end pingpong ----------------------------------------------------------------------------

# ---- campaign_bench (owner: campaign; common/campaign) -------------------------------------
# The 1000-run default campaign with 1 and 2 jobs against the nominal in-process loop, same run.
add_executable(campaign_bench campaign_bench.cpp)
target_link_libraries(campaign_bench PRIVATE tsmpc_campaign tsmpc_metrics tsmpc_warnings)
target_compile_definitions(campaign_bench PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# ---- end campaign_bench ----------------------------------------------------------------------
