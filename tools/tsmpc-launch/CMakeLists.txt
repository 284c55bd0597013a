# tsmpc-launch: native runner of a Docker Compose file (docs/launch.md).
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

# The logic lives in a small library so that tests/tools can unit-test the parser.
add_library(tsmpc_launch STATIC compose.cpp engine.cpp supervisor.cpp)
target_include_directories(tsmpc_launch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tsmpc_launch PUBLIC yaml-cpp spdlog::spdlog PRIVATE tsmpc_proc tsmpc_shm tsmpc_deploy nlohmann_json::nlohmann_json tsmpc_warnings)

add_executable(tsmpc-launch main.cpp)
target_link_libraries(tsmpc-launch PRIVATE tsmpc_launch tsmpc_proc tsmpc_control yaml-cpp CLI11::CLI11 spdlog::spdlog tsmpc_warnings)
