find_package(SUNDIALS REQUIRED)

# The built-in model: deploy/models/qtw.yaml, embedded (a system file without `model:` flies it).
set(builtin_model ${CMAKE_CURRENT_BINARY_DIR}/builtin_model.cpp)
add_custom_command(OUTPUT ${builtin_model}
  COMMAND ${CMAKE_COMMAND} -DIN=${PROJECT_SOURCE_DIR}/deploy/models/qtw.yaml -DOUT=${builtin_model}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_model.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/deploy/models/qtw.yaml ${CMAKE_CURRENT_SOURCE_DIR}/embed_model.cmake
  COMMENT "Embedding deploy/models/qtw.yaml")

add_library(tsmpc_control STATIC
  ts_model.cpp prediction.cpp mpc.cpp blend.cpp plant.cpp plant_spec.cpp noise.cpp
  simulated_plant.cpp config.cpp closed_loop.cpp ${builtin_model})
target_include_directories(tsmpc_control PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_control
  PUBLIC tsmpc_qp tsmpc_model Eigen3::Eigen yaml-cpp
  PRIVATE tsmpc_proc tsmpc_warnings SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunnonlinsolfixedpoint_shared)
