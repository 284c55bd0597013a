# Build time: the suite is built from scratch by the test command on a 2-core machine, so every
# translation unit counts (docs/performance.md: the test command's row of "Current figures").
#
# - Unity builds: a target's sources are compiled in batches of TSMPC_UNITY_BATCH files, so the
#   heavy third-party headers (Eigen, Fast DDS and the generated types, yaml-cpp, nlohmann-json,
#   CLI11, spdlog, gtest) are parsed and their templates instantiated once per batch instead of
#   once per file. Sources keep their helpers in named namespaces or with distinct names, so a
#   batch compiles as the separate files did. TSMPC_UNITY_BUILD=OFF compiles file by file.
# - Tests compile at -O1: their own code is assertions and set-up; the code under test is in the
#   libraries, at the build type's level. x86-64 floating point gives the same bits at -O1 and
#   -O3 (no FMA contraction without -mfma, no reassociation without -ffast-math), so the tests'
#   own reference computations are unchanged.
# Precompiled headers were measured and are not used: with GCC 12 a header set this large made
# every file slower (vehicle.cpp 12 s -> 31 s, dense_qp.cpp 20 s -> 47 s).

option(TSMPC_UNITY_BUILD "Compile each target's sources in batches (unity build)" ON)
set(TSMPC_UNITY_BATCH 8 CACHE STRING "Sources per unity batch")
set(TSMPC_TEST_OPT_FLAGS "$<$<CONFIG:Release>:-O1>" CACHE STRING "Extra compile flags of the test executables")

# The targets defined in `dir` and below.
function(_tsmpc_targets_below dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    _tsmpc_targets_below(${sub} below)
    list(APPEND targets ${below})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

# Call once, after every target is defined.
function(tsmpc_build_time_settings)
  _tsmpc_targets_below(${PROJECT_SOURCE_DIR} targets)
  foreach(t IN LISTS targets)
    get_target_property(type ${t} TYPE)
    if(NOT type MATCHES "^(EXECUTABLE|STATIC_LIBRARY|OBJECT_LIBRARY)$" OR t STREQUAL "tsmpc_idl")
      continue()  # the generated code compiles as fastddsgen wrote it
    endif()
    if(TSMPC_UNITY_BUILD)
      set_target_properties(${t} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${TSMPC_UNITY_BATCH})
      # A class whose member's type is in an anonymous namespace is fine in its own file; GCC
      # warns only because the batch includes that file.
      target_compile_options(${t} PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-subobject-linkage>)
    endif()
    get_target_property(libs ${t} LINK_LIBRARIES)
    if(libs AND "${libs}" MATCHES "GTest::")
      target_compile_options(${t} PRIVATE ${TSMPC_TEST_OPT_FLAGS})
    endif()
  endforeach()
endfunction()
