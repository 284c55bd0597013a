find_package(SQLite3 REQUIRED)
find_package(nlohmann_json REQUIRED)

add_library(tsmpc_recording STATIC
  schema.cpp
  run_writer.cpp
  run_reader.cpp
  loop_rows.cpp
  run_config.cpp)
target_include_directories(tsmpc_recording PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_recording
  PUBLIC SQLite::SQLite3 Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json tsmpc_warnings)
