# tsmpc-launch: parser unit tests and end-to-end runs of the built launcher on /bin/sh services.
if(TARGET tsmpc-launch)
  add_executable(test_launch test_launch.cpp)
  target_link_libraries(test_launch PRIVATE tsmpc_launch tsmpc_proc GTest::gtest_main tsmpc_warnings)
  target_compile_definitions(test_launch PRIVATE TSMPC_LAUNCH_EXE="$<TARGET_FILE:tsmpc-launch>")
  add_dependencies(test_launch tsmpc-launch)
  gtest_discover_tests(test_launch DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)
endif()
