# Monte Carlo campaigns: the campaign file, sampling, the runner and the campaign database.
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 of the campaign file (libssl-dev, a dependency of libfastrtps-dev)
find_package(nlohmann_json REQUIRED)

add_library(tsmpc_campaign STATIC spec.cpp sampling.cpp campaign_db.cpp runner.cpp)
target_include_directories(tsmpc_campaign PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_campaign
  PUBLIC tsmpc_control tsmpc_tuning tsmpc_metrics Threads::Threads
  PRIVATE SQLite::SQLite3 OpenSSL::Crypto nlohmann_json::nlohmann_json tsmpc_warnings)

# The campaign report (`tsmpc-analyze campaign`, report.hpp): a library of its own, so the runner
# does not link the run analysis and gnuplot.
add_library(tsmpc_campaign_report STATIC report.cpp report_plot.cpp)
target_link_libraries(tsmpc_campaign_report
  PUBLIC tsmpc_campaign
  PRIVATE tsmpc_analysis tsmpc_proc nlohmann_json::nlohmann_json tsmpc_warnings)
