add_executable(tsmpc-campaign main.cpp)
target_link_libraries(tsmpc-campaign PRIVATE tsmpc_campaign tsmpc_warnings)
