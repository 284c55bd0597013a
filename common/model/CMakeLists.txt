# A plant described as data: the model file read, compiled (muParser) and checked, and the T-S
# model it derives. Depends on no other tsmpc library.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MUPARSER REQUIRED IMPORTED_TARGET muparser>=2.3)  # libmuparser-dev
find_package(OpenSSL REQUIRED)  # SHA-256 of the model file (libssl-dev, a dependency of libfastrtps-dev)

add_library(tsmpc_model STATIC expression.cpp program.cpp checks.cpp model.cpp model_file.cpp evaluator.cpp
  sha256.cpp)
target_include_directories(tsmpc_model PUBLIC ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tsmpc_model
  PUBLIC Eigen3::Eigen
  PRIVATE PkgConfig::MUPARSER yaml-cpp OpenSSL::Crypto tsmpc_warnings)
