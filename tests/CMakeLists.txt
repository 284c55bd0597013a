find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(support)  # helpers shared by the areas
add_subdirectory(code)     # checks of the sources themselves

# One folder per area; each registers its own tests with gtest_discover_tests or add_test.
foreach(area proc qp model control tuning recording metrics deploy dds loop integration trust tools analysis security multihost swap reproduce container campaign_report campaign mcap docs bridge netimpair)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
