# Helpers shared by the test executables.
# tsmpc_test_alloc: heap allocations counted in a test (allocation_counter.hpp). Eigen allocates
# through malloc, not operator new, so malloc/calloc/realloc are wrapped too (GNU ld --wrap); an
# executable linking it gets the wrappers' object and the link options.
add_library(tsmpc_test_alloc OBJECT allocation_counter.cpp)
target_include_directories(tsmpc_test_alloc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tsmpc_test_alloc PRIVATE tsmpc_warnings)
target_link_options(tsmpc_test_alloc INTERFACE "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc")

# tsmpc_qtw_reference: the quad-tilt-wing written by hand (qtw_reference.hpp), the oracle the model
# file and its derivation are held to (bench/model_bench links it too).
add_library(tsmpc_qtw_reference STATIC qtw_reference.cpp)
target_include_directories(tsmpc_qtw_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tsmpc_qtw_reference PUBLIC Eigen3::Eigen PRIVATE tsmpc_warnings)

# tsmpc_test_campaign_schema1: the SQL of campaign database schema 1 (campaign_schema1.hpp).
find_package(SQLite3 REQUIRED)
add_library(tsmpc_test_campaign_schema1 INTERFACE)
target_include_directories(tsmpc_test_campaign_schema1 INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tsmpc_test_campaign_schema1 INTERFACE SQLite::SQLite3)
