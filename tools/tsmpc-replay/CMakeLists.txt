add_executable(tsmpc-replay main.cpp)
target_link_libraries(tsmpc-replay PRIVATE tsmpc_mcap tsmpc_dds tsmpc_warnings)
