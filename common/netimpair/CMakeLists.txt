# Delay, jitter and loss decisions of the userspace impairer and the statistics of its probe.
add_library(tsmpc_netimpair STATIC netimpair.cpp)
target_include_directories(tsmpc_netimpair PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_netimpair PRIVATE tsmpc_warnings)
