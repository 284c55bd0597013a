# tsmpc_mcap: an MCAP writer (Debian 12 packages no MCAP library), the run database as the DDS
# samples it recorded (also tsmpc-replay's source) and their export to MCAP.
find_library(ZSTD_LIBRARY zstd REQUIRED)
find_path(ZSTD_INCLUDE_DIR zstd.h REQUIRED)
find_package(nlohmann_json REQUIRED)

# The IDL text, compiled in: regenerated whenever idl/tsmpc.idl changes.
set(TSMPC_IDL_SOURCE ${PROJECT_SOURCE_DIR}/idl/tsmpc.idl)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${TSMPC_IDL_SOURCE})
file(READ ${TSMPC_IDL_SOURCE} TSMPC_IDL_TEXT)
configure_file(idl_text.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/idl_text.cpp @ONLY)

add_library(tsmpc_mcap STATIC writer.cpp run_samples.cpp export.cpp replay.cpp ${CMAKE_CURRENT_BINARY_DIR}/idl_text.cpp)
target_include_directories(tsmpc_mcap PUBLIC ${PROJECT_SOURCE_DIR}/common PRIVATE ${ZSTD_INCLUDE_DIR})
target_link_libraries(tsmpc_mcap
  PUBLIC tsmpc_recording tsmpc_dds tsmpc_loop
  PRIVATE ${ZSTD_LIBRARY} nlohmann_json::nlohmann_json tsmpc_warnings)
