#pragma once
// The Eigen types built on the problem's dimensions (control/dimensions.hpp).
#include <Eigen/Dense>
#include <array>
#include <cstdint>

#include "control/dimensions.hpp"

namespace tsmpc::control {

using Vec6 = Eigen::Matrix<double, kNx, 1>;
using Vec3 = Eigen::Matrix<double, kNu, 1>;
using Mat6 = Eigen::Matrix<double, kNx, kNx>;
using Mat63 = Eigen::Matrix<double, kNx, kNu>;
using Mat36 = Eigen::Matrix<double, kNy, kNx>;
using Weights = std::array<double, kRegions>;

}  // namespace tsmpc::control
