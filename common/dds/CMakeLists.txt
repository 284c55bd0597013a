# tsmpc_dds: RAII DDS entities, the QoS of every topic, validation, signals, logging.
# Added from idl/CMakeLists.txt (it needs the generated types of tsmpc_idl).
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)

add_library(tsmpc_dds STATIC
  src/entities.cpp
  src/qos.cpp
  src/validate.cpp
  src/signals.cpp
  src/log.cpp
  src/service.cpp
  src/security.cpp
  src/admission.cpp
  src/admission_gate.cpp
  src/loop_batch.cpp
  src/peer_table.cpp
  src/intrusions.cpp
  src/region_partitions.cpp
  src/run_events.cpp)
target_include_directories(tsmpc_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_dds PUBLIC tsmpc_deploy tsmpc_idl spdlog::spdlog CLI11::CLI11 Threads::Threads PRIVATE tsmpc_warnings)

# tsmpc_shm: removal of Fast DDS shared-memory files nobody holds (no Fast DDS dependency, so
# that the launcher can use it).
add_library(tsmpc_shm STATIC src/shm.cpp)
target_include_directories(tsmpc_shm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tsmpc_shm PRIVATE tsmpc_warnings)
