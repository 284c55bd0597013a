#pragma once
// The quad-tilt-wing written by hand, independently of deploy/models/qtw.yaml and of the model
// library: attitude dynamics in VTOL mode (paper eq. 23), the rotor mixer (eq. 24), the quasi-LPV
// form and its T-S decomposition (paper sec. IV-A/B, reference sec. 2: premises theta1 = phi_dot,
// theta2 = psi_dot, four vertex models, eq. 25-27) and a fixed-step RK4. The oracle the tests (and
// bench/model_bench) hold the model file, its derivation and CVODE to. Fixed sizes on purpose.
#include <Eigen/Dense>
#include <array>

namespace tsmpc::qtw {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec3 = Eigen::Matrix<double, 3, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat63 = Eigen::Matrix<double, 6, 3>;
using Mat36 = Eigen::Matrix<double, 3, 6>;
using Weights = std::array<double, 4>;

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

/// Nonlinear right-hand side x_dot = f(x, u) of eq. (23). No allocation.
Vec6 attitude_rhs(const VehicleParams& p, const Vec6& x, const Vec3& u);

/// Squared rotor speeds omega_i^2 that produce the torques u (least-norm solution of eq. 24).
Eigen::Vector4d rotor_speeds_squared(const VehicleParams& p, const Vec3& u);

/// Fixed-step classical RK4 of eq. (23).
Vec6 rk4_advance(const VehicleParams& p, const Vec6& x, const Vec3& u, double dt, int substeps);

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

struct Memberships {
  std::array<double, 2> theta{0.0, 0.0};      ///< premise values (before clamping)
  Weights mu{0.25, 0.25, 0.25, 0.25};         ///< OA1..OA4
  std::array<bool, 2> clamped{false, false};  ///< premise p was clamped
  bool outside() const { return clamped[0] || clamped[1]; }
};

/// Premise variables of eq. (25)-(26): (phi_dot, psi_dot).
std::array<double, 2> premises(const Vec6& x);

/// Weights of eq. (27), OA order (lo,lo), (lo,hi), (hi,lo), (hi,hi), a premise outside its
/// bounds clamped and reported.
Memberships memberships(const PremiseBounds& bounds, const Vec6& x);

/// State matrix A(theta1, theta2) of the quasi-LPV form (reference sec. 2).
Mat6 lpv_state_matrix(const VehicleParams& p, double theta1, double theta2);

/// A(theta) with the constant input and output matrices B and C.
LinearModel lpv_model(const VehicleParams& p, double theta1, double theta2);

/// Premise values (theta1, theta2) of vertex `region` (0-based, OA1 = 0).
std::array<double, 2> vertex_premises(const PremiseBounds& b, int region);

/// The four vertex models OA1..OA4 at the premise bounds.
std::array<LinearModel, 4> vertex_models(const VehicleParams& p, const PremiseBounds& b);

}  // namespace tsmpc::qtw
