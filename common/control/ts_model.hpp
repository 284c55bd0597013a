#pragma once
// Takagi-Sugeno decomposition of the attitude model by sector nonlinearity (paper sec. IV-A/B,
// reference sec. 2): premises theta1 = phi_dot, theta2 = psi_dot, four vertex models, and the
// membership functions of eq. (25)-(27). The split is exact: A(theta(x)) x + B u = f(x, u).
#include <array>

#include "control/types.hpp"
#include "control/vehicle.hpp"

namespace tsmpc::control {

/// Continuous-time linear model x_dot = A x + B u, y = C x.
struct LinearModel {
  Mat6 A = Mat6::Zero();
  Mat63 B = Mat63::Zero();
  Mat36 C = Mat36::Zero();
};

/// Region of validity of the T-S model: theta_p in [lo_p, hi_p].
struct PremiseBounds {
  std::array<double, 2> lo{-1.0, -1.0};  ///< lower bounds of theta1, theta2 (rad/s)
  std::array<double, 2> hi{1.0, 1.0};    ///< upper bounds of theta1, theta2 (rad/s)
};

/// Memberships of one state: what the estimator publishes and the blender uses.
struct Memberships {
  std::array<double, 2> theta{0.0, 0.0};  ///< premise values as measured (before clamping)
  Weights mu{0.25, 0.25, 0.25, 0.25};     ///< weights of OA1..OA4, in [0,1], summing to 1
  std::array<bool, 2> clamped{false, false};  ///< premise p was outside [lo_p, hi_p] and clamped
  bool outside() const { return clamped[0] || clamped[1]; }
};

/// Premise variables of eq. (25)-(26): (phi_dot, psi_dot).
std::array<double, 2> premises(const Vec6& x);

/// Weights mu_j(theta(x)) of eq. (27), OA order (lo,lo), (lo,hi), (hi,lo), (hi,hi).
/// A premise outside its bounds is clamped and reported in `clamped`. Real-time safe.
Memberships memberships(const PremiseBounds& bounds, const Vec6& x);

/// State matrix A(theta1, theta2) of the quasi-LPV form (reference sec. 2).
Mat6 lpv_state_matrix(const VehicleParams& p, double theta1, double theta2);

/// The constant input and output matrices B and C.
LinearModel lpv_model(const VehicleParams& p, double theta1, double theta2);

/// The four vertex models OA1..OA4 at the premise bounds.
std::array<LinearModel, kRegions> vertex_models(const VehicleParams& p, const PremiseBounds& b);

/// Premise values (theta1, theta2) of vertex `region` (0-based, OA1 = 0).
std::array<double, 2> vertex_premises(const PremiseBounds& b, int region);

/// Throws std::invalid_argument when lo >= hi or a bound is not finite.
void validate(const PremiseBounds& b);

}  // namespace tsmpc::control
