# tsmpcctl: live swap and status of a running deployment over the DDS admin topics
# (docs/operations.md).
find_package(CLI11 REQUIRED)
add_executable(tsmpcctl main.cpp)
# tsmpc_control: the tuning file is checked against --system before a worker is started.
target_link_libraries(tsmpcctl PRIVATE tsmpc_proc tsmpc_dds tsmpc_control CLI11::CLI11 tsmpc_warnings)
set_target_properties(tsmpcctl PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${TSMPC_RUNTIME_DIR})
