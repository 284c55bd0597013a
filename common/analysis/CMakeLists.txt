find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)

add_library(tsmpc_analysis STATIC record.cpp analyze.cpp actuation.cpp writers.cpp plot.cpp gnuplot.cpp)
target_include_directories(tsmpc_analysis PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_analysis
  PUBLIC tsmpc_recording tsmpc_metrics tsmpc_control
  PRIVATE tsmpc_proc tsmpc_tuning nlohmann_json::nlohmann_json fmt::fmt tsmpc_warnings)
