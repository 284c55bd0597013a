add_executable(tsmpc-reproduce main.cpp reproduce.cpp)
target_link_libraries(tsmpc-reproduce PRIVATE tsmpc_proc tsmpc_tuning tsmpc_analysis tsmpc_warnings)
# The pipeline runs the distributed system through tsmpc-launch from the same bin directory.
add_dependencies(tsmpc-reproduce tsmpc-launch tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
