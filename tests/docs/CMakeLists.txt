# docs.check: every log text quoted in README.md and docs/*.md exists in the code, and every
# command line of their code blocks parses (our programs' --help, the benchmarks' options, the
# scripts' case labels); conventions in scripts/check-docs.py. Programs whose target is in this
# build must be built; a program with no target here (one being written) is only noted. The
# benchmarks' options are read from their sources (no binary needed).
find_package(Python3 REQUIRED COMPONENTS Interpreter)  # install-deps.sh brings it (fastdds-tools needs it)
set(_programs tsmpc-sim tsmpc-tune tsmpc-analyze tsmpc-launch tsmpcctl tsmpc-reproduce tsmpc-campaign
    tsmpc-bridge tsmpc-replay tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder)
set(_targets "")
foreach(p ${_programs})
  string(APPEND _targets "$<$<TARGET_EXISTS:${p}>:${p},>")
endforeach()
add_test(NAME docs.check
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check-docs.py
                 --root ${PROJECT_SOURCE_DIR} --bin ${TSMPC_RUNTIME_DIR} --targets "${_targets}")
set_tests_properties(docs.check PROPERTIES TIMEOUT 300)
