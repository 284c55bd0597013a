add_executable(tsmpc-tune main.cpp)
target_link_libraries(tsmpc-tune PRIVATE tsmpc_tuning tsmpc_warnings)
