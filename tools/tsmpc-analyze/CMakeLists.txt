add_executable(tsmpc-analyze main.cpp)
target_link_libraries(tsmpc-analyze PRIVATE tsmpc_analysis tsmpc_campaign_report tsmpc_mcap tsmpc_warnings)
