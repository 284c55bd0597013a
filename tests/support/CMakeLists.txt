# Helpers shared by the test executables.
# tsmpc_test_alloc: heap allocations counted in a test (allocation_counter.hpp). Eigen allocates
# through malloc, not operator new, so malloc/calloc/realloc are wrapped too (GNU ld --wrap); an
# executable linking it gets the wrappers' object and the link options.
add_library(tsmpc_test_alloc OBJECT allocation_counter.cpp)
target_include_directories(tsmpc_test_alloc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tsmpc_test_alloc PRIVATE tsmpc_warnings)
target_link_options(tsmpc_test_alloc INTERFACE "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc")
