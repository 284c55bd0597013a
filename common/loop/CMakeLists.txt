# The services' decisions (blend scheduling, handover, the plant's step clock, the recorder's
# completeness): plain classes with no DDS entity in them and time passed in, unit-tested in
# tests/loop. The services' main() files wire them to readers and writers.
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
file(GLOB TSMPC_LOOP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(tsmpc_loop STATIC ${TSMPC_LOOP_SOURCES})
target_include_directories(tsmpc_loop PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_loop PUBLIC tsmpc_deploy tsmpc_idl tsmpc_control
                      PRIVATE tsmpc_metrics nlohmann_json::nlohmann_json fmt::fmt tsmpc_warnings)
