# Command-line tools (not services): each folder is one program's wiring and CLI.
foreach(tool tsmpc-sim tsmpc-tune tsmpc-analyze tsmpc-launch tsmpcctl tsmpc-reproduce tsmpc-campaign tsmpc-replay tsmpc-impair)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${tool}/CMakeLists.txt)
    add_subdirectory(${tool})
  endif()
endforeach()
