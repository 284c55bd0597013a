# The live view's libraries (the bridge, services/bridge, is their wiring):
#   tsmpc_view      the Foxglove protocol, the client queues and the bridge's client side (channels,
#                   send batching, the end-of-run closing, the unforwarded counts): no network or
#                   DDS code (the server is behind view::Outlet), unit-tested in tests/bridge;
#   tsmpc_ws        the WebSocket server (websocketpp 0.8.2, not valid C++20): the one C++17 target;
#   tsmpc_view_dds  the DDS side: readers and the recorder's batches forwarded to the channels.
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)

add_library(tsmpc_view STATIC protocol.cpp session.cpp site.cpp flusher.cpp front.cpp closing.cpp unforwarded.cpp
                              receive_order.cpp)
target_include_directories(tsmpc_view PUBLIC ${PROJECT_SOURCE_DIR}/common)
# spdlog: the client side logs to the service's logger (front.hpp).
target_link_libraries(tsmpc_view PUBLIC spdlog::spdlog PRIVATE nlohmann_json::nlohmann_json fmt::fmt tsmpc_warnings)

add_library(tsmpc_ws STATIC ws_server.cpp)
set_target_properties(tsmpc_ws PROPERTIES CXX_STANDARD 17)
target_include_directories(tsmpc_ws PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_ws PRIVATE Threads::Threads)

# tsmpc_dds is defined later (from idl/, on the generated types); CMake resolves the name at
# generation time.
add_library(tsmpc_view_dds STATIC forward.cpp)
target_link_libraries(tsmpc_view_dds PUBLIC tsmpc_view tsmpc_dds PRIVATE tsmpc_warnings)
