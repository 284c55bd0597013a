# tsmpc-bridge: the live view. Foxglove WebSocket protocol + the built-in web page on one port.
# Its logic is common/view (tsmpc_view, unit-tested; tsmpc_view_dds, its DDS side); the WebSocket
# server (websocketpp 0.8.2, not valid C++20) is the one C++17 target, tsmpc_ws (common/view).

# The page's assets and the IDL, embedded.
file(GLOB TSMPC_WWW RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}/www CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/www/*)
list(TRANSFORM TSMPC_WWW PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/www/ OUTPUT_VARIABLE TSMPC_WWW_PATHS)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/assets.cpp)
add_custom_command(OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DOUT=${embedded} -DBASE=${CMAKE_CURRENT_SOURCE_DIR}/www "-DFILES=${TSMPC_WWW}"
          -DIDL=${PROJECT_SOURCE_DIR}/idl/tsmpc.idl -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${TSMPC_WWW_PATHS} ${PROJECT_SOURCE_DIR}/idl/tsmpc.idl ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding the bridge's web page and IDL" VERBATIM)

add_executable(tsmpc-bridge main.cpp ${embedded})
target_include_directories(tsmpc-bridge PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tsmpc-bridge PRIVATE tsmpc_service_util tsmpc_view_dds tsmpc_ws tsmpc_warnings)
set_target_properties(tsmpc-bridge PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${TSMPC_RUNTIME_DIR})
