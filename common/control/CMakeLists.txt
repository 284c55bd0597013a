find_package(SUNDIALS REQUIRED)

add_library(tsmpc_control STATIC
  vehicle.cpp ts_model.cpp prediction.cpp mpc.cpp blend.cpp plant.cpp plant_spec.cpp noise.cpp
  simulated_plant.cpp config.cpp closed_loop.cpp)
target_include_directories(tsmpc_control PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_control
  PUBLIC tsmpc_qp Eigen3::Eigen yaml-cpp
  PRIVATE tsmpc_warnings SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunnonlinsolfixedpoint_shared)
