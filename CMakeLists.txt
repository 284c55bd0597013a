cmake_minimum_required(VERSION 3.25)
project(tsmpc VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the control loop and the benchmarks are meant to run optimised.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TSMPC_BUILD_TESTS "Build the test suite" ON)
option(TSMPC_BUILD_BENCH "Build the benchmarks" ON)

# Warnings apply to our own targets only (generated DDS code is compiled without them).
add_library(tsmpc_warnings INTERFACE)
target_compile_options(tsmpc_warnings INTERFACE -Wall -Wextra -Wpedantic)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)

set(TSMPC_RUNTIME_DIR ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${TSMPC_RUNTIME_DIR})

# Each area owns its own CMakeLists; optional ones are added when present.
add_subdirectory(common)
foreach(dir idl services tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

if(TSMPC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TSMPC_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

include(cmake/build_time.cmake)
tsmpc_build_time_settings()
