# The five DDS services (eight processes: four mpc-workers). Wiring, QoS and CLI only:
# the control math is common/control (tsmpc_control), the DDS layer common/dds (tsmpc_dds).
add_library(tsmpc_service_util INTERFACE)
target_include_directories(tsmpc_service_util INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_service_util INTERFACE tsmpc_dds tsmpc_control tsmpc_loop)

find_package(nlohmann_json REQUIRED)

function(tsmpc_service name dir)
  add_executable(${name} ${dir}/main.cpp)
  target_link_libraries(${name} PRIVATE tsmpc_service_util tsmpc_warnings ${ARGN})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${TSMPC_RUNTIME_DIR})
endfunction()

tsmpc_service(tsmpc-plant plant tsmpc_recording nlohmann_json::nlohmann_json)
tsmpc_service(tsmpc-estimator estimator)
tsmpc_service(tsmpc-mpc-worker mpc-worker)
tsmpc_service(tsmpc-blender blender)
tsmpc_service(tsmpc-recorder recorder tsmpc_recorder)
add_subdirectory(bridge)  # tsmpc-bridge: the live view (its own CMakeLists: embedded page, C++17 WebSocket target)
