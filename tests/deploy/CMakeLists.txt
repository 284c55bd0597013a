# The deployment table (common/deploy) against the files that restate it: deploy/compose.yaml
# (parsed with tsmpc-launch's parser) and the permissions deploy/security/init.sh generates.
add_executable(test_deploy test_deployment.cpp)
target_link_libraries(test_deploy PRIVATE tsmpc_deploy tsmpc_dds tsmpc_launch GTest::gtest_main tsmpc_warnings)
target_compile_definitions(test_deploy PRIVATE TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_deploy)
