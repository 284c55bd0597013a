add_executable(tsmpc-sim main.cpp)
target_link_libraries(tsmpc-sim PRIVATE tsmpc_control tsmpc_proc tsmpc_warnings)
