# The report's conclusions are a library of their own so tests/reproduce can unit-test them.
add_library(tsmpc_reproduce_conclusions STATIC conclusions.cpp)
target_include_directories(tsmpc_reproduce_conclusions PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(fmt REQUIRED)
target_link_libraries(tsmpc_reproduce_conclusions PRIVATE tsmpc_analysis fmt::fmt tsmpc_warnings)
add_executable(tsmpc-reproduce main.cpp reproduce.cpp pipeline.cpp study.cpp robustness.cpp)
target_link_libraries(tsmpc-reproduce PRIVATE tsmpc_proc tsmpc_reproduce_conclusions tsmpc_tuning tsmpc_analysis
  tsmpc_campaign_report tsmpc_warnings)
# The pipeline runs the distributed system through tsmpc-launch from the same bin directory.
add_dependencies(tsmpc-reproduce tsmpc-launch tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
