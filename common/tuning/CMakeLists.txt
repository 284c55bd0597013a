# Tuners of the local MPCs: the paper's analytical tuner (sec. III) and the PSO baseline.
# The LMI of eq. (15)-(16) is solved with DSDP (Debian libdsdp-dev: dsdp/dsdp5.h, -ldsdp).
find_path(DSDP_INCLUDE_DIR dsdp5.h PATH_SUFFIXES dsdp REQUIRED)
find_library(DSDP_LIBRARY dsdp REQUIRED)
find_package(fmt REQUIRED)

add_library(tsmpc_tuning STATIC sdp.cpp erank.cpp analytical.cpp pso.cpp report.cpp certify.cpp membership_grid.cpp)
target_include_directories(tsmpc_tuning PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_include_directories(tsmpc_tuning PRIVATE ${DSDP_INCLUDE_DIR})
target_link_libraries(tsmpc_tuning
  PUBLIC tsmpc_control Threads::Threads
  PRIVATE ${DSDP_LIBRARY} fmt::fmt tsmpc_warnings)
