#pragma once
// Quad-tilt-wing attitude dynamics in VTOL mode (paper eq. 23) and the rotor mixer (eq. 24).
#include "control/types.hpp"

namespace tsmpc::control {

/// Vehicle constants. Defaults: the reference's public QTW model (0.91 kg).
struct VehicleParams {
  double Ixx = 0.03504;    ///< roll inertia, kg m^2
  double Iyy = 0.02011;    ///< pitch inertia, kg m^2
  double Izz = 0.05504;    ///< yaw inertia, kg m^2
  double k = 5e-6;         ///< rotor lift coefficient, N s^2 (mixer only)
  double l = 0.2;          ///< arm length, m (mixer only)
  double lambda_tr = 0.1;  ///< torque/force ratio, m (mixer only)

  double a1() const { return (Iyy - Izz) / Ixx; }
  double a2() const { return (Izz - Ixx) / Iyy; }
  double a3() const { return (Ixx - Iyy) / Izz; }
};

/// Nonlinear right-hand side x_dot = f(x, u) of eq. (23). Real-time safe (no allocation).
Vec6 attitude_rhs(const VehicleParams& p, const Vec6& x, const Vec3& u);

/// Squared rotor speeds omega_i^2 that produce the torques u (least-norm solution of eq. 24,
/// the mixer is 3x4). For diagnostics only; the controller works in torques.
Eigen::Vector4d rotor_speeds_squared(const VehicleParams& p, const Vec3& u);

/// Throws std::invalid_argument naming the field when a parameter is not finite and positive.
void validate(const VehicleParams& p);

}  // namespace tsmpc::control
