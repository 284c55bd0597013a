# The services' decisions (blend scheduling, handover, the plant's step clock, the recorder's
# completeness): plain classes with no DDS entity in them and time passed in, unit-tested in
# tests/loop. The services' main() files wire them to readers and writers.
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
file(GLOB TSMPC_LOOP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM TSMPC_LOOP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/recorder.cpp)
add_library(tsmpc_loop STATIC ${TSMPC_LOOP_SOURCES})
target_include_directories(tsmpc_loop PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_loop PUBLIC tsmpc_deploy tsmpc_idl tsmpc_dds tsmpc_control
                      PRIVATE tsmpc_metrics tsmpc_recording nlohmann_json::nlohmann_json fmt::fmt tsmpc_warnings)

# The recorder's rows and start-up (recorder.hpp): on the run database's row types, so only the
# recorder and its tests link it.
add_library(tsmpc_recorder STATIC recorder.cpp)
target_link_libraries(tsmpc_recorder PUBLIC tsmpc_loop tsmpc_recording
                      PRIVATE nlohmann_json::nlohmann_json fmt::fmt tsmpc_warnings)
