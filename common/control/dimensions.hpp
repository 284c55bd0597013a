#pragma once
// The dimensions of the QTW attitude problem: the one definition every layer uses (the IDL's
// array sizes are checked against it in tsmpc/dds/topics.hpp). No Eigen here, so the DDS layer
// can include it.

namespace tsmpc::control {

inline constexpr int kNx = 6;          ///< plant states: phi, phi_dot, theta, theta_dot, psi, psi_dot
inline constexpr int kNu = 3;          ///< inputs: tau_phi, tau_theta, tau_psi
inline constexpr int kNy = 3;          ///< outputs: phi, theta, psi
inline constexpr int kNa = kNx + kNy;  ///< augmented state (Wang 2009): [dx_m; y]
inline constexpr int kRegions = 4;     ///< T-S vertices / local controllers OA1..OA4

}  // namespace tsmpc::control
