#pragma once
// Fixed sizes of the QTW attitude problem and the Eigen types built on them.
#include <Eigen/Dense>
#include <array>
#include <cstdint>

namespace tsmpc::control {

inline constexpr int kNx = 6;       ///< plant states: phi, phi_dot, theta, theta_dot, psi, psi_dot
inline constexpr int kNu = 3;       ///< inputs: tau_phi, tau_theta, tau_psi
inline constexpr int kNy = 3;       ///< outputs: phi, theta, psi
inline constexpr int kNa = kNx + kNy;  ///< augmented state (Wang 2009): [dx_m; y]
inline constexpr int kRegions = 4;  ///< T-S vertices / local controllers OA1..OA4

using Vec6 = Eigen::Matrix<double, kNx, 1>;
using Vec3 = Eigen::Matrix<double, kNu, 1>;
using Mat6 = Eigen::Matrix<double, kNx, kNx>;
using Mat63 = Eigen::Matrix<double, kNx, kNu>;
using Mat36 = Eigen::Matrix<double, kNy, kNx>;
using Weights = std::array<double, kRegions>;

}  // namespace tsmpc::control
