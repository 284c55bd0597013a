# tsmpc_deploy: what the deployment is (its services, their participant ids, the topics each
# writes and reads, the start-up counts that follow), the topic names and the log rate limit.
# Below both common/dds and common/loop; no DDS in it.
add_library(tsmpc_deploy STATIC deployment.cpp)
target_include_directories(tsmpc_deploy PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_deploy PRIVATE tsmpc_warnings)
