# deploy/compose.yaml in podman containers (tsmpc-launch up --engine podman) records the run the
# native launcher records, bit for bit. Label `container`: `ctest -L container` runs these alone.
# The image is made from this build's programs (fixture.sh image: container-image.sh
# --from-build, cached by the hash of its inputs); the cleanup removes what a killed test left.
if(TARGET tsmpc-launch)
  set(_fixture ${CMAKE_CURRENT_SOURCE_DIR}/fixture.sh)
  set(_image_name ${CMAKE_CURRENT_BINARY_DIR}/image-name)
  add_test(NAME container.image COMMAND bash ${_fixture} image ${CMAKE_BINARY_DIR} ${_image_name})
  # The image build (apt, dpkg) would load the machine under the timing-sensitive DDS tests.
  set_tests_properties(container.image PROPERTIES FIXTURES_SETUP container_image LABELS container
                       TIMEOUT 1500 RESOURCE_LOCK dds_processes)
  add_test(NAME container.cleanup COMMAND bash ${_fixture} cleanup tsmpc-ct-podman)
  set_tests_properties(container.cleanup PROPERTIES FIXTURES_CLEANUP container_image LABELS container
                       TIMEOUT 120)

  add_executable(test_container test_container.cpp ${PROJECT_SOURCE_DIR}/tests/integration/process.cpp)
  target_include_directories(test_container PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
  target_link_libraries(test_container PRIVATE tsmpc_proc tsmpc_dds tsmpc_shm tsmpc_recording tsmpc_control GTest::gtest_main
                        tsmpc_warnings)
  target_compile_definitions(test_container PRIVATE
    TSMPC_BIN_DIR="${TSMPC_RUNTIME_DIR}" TSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TSMPC_LAUNCH_EXE="$<TARGET_FILE:tsmpc-launch>" TSMPC_IMAGE_NAME_FILE="${_image_name}")
  add_dependencies(test_container tsmpc-launch tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender
                   tsmpc-recorder)
  gtest_discover_tests(test_container PROPERTIES TIMEOUT 300 RESOURCE_LOCK dds_processes
                       FIXTURES_REQUIRED container_image LABELS container)
endif()
