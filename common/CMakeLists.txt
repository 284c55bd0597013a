# The libraries the services and tools share. Order matters: later ones link earlier ones.
foreach(area deploy proc qp model control tuning recording mcap metrics analysis campaign netimpair view)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
# The DDS layer needs the generated IDL types, so it is added from idl/CMakeLists.txt's sibling
# (see the top-level: idl/ is added after common/, and common/dds is added by idl/).
