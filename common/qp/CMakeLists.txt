# Hand-written dense QP solver (Goldfarb-Idnani dual active set) and its KKT checker.
add_library(tsmpc_qp STATIC dense_qp.cpp kkt.cpp)
target_include_directories(tsmpc_qp PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_qp PUBLIC Eigen3::Eigen PRIVATE tsmpc_warnings)
