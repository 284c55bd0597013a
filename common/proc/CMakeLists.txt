# Child processes (spawn, wait with a timeout, stop, reap), the own-executable path and output
# files written whole (files.hpp); no DDS,
# so the launcher, the tools, the benchmarks and the tests all use it.
add_library(tsmpc_proc STATIC process.cpp files.cpp)
target_include_directories(tsmpc_proc PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_proc PRIVATE tsmpc_warnings)
