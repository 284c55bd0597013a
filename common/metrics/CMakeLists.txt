add_library(tsmpc_metrics STATIC indexes.cpp)
target_include_directories(tsmpc_metrics PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_metrics PRIVATE tsmpc_warnings)
