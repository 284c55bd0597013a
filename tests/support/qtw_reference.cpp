#include "qtw_reference.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace tsmpc::qtw {

Vec6 attitude_rhs(const VehicleParams& p, const Vec6& x, const Vec3& u) {
  Vec6 dx;
  dx[0] = x[1];
  dx[1] = u[0] / p.Ixx + p.a1() * x[3] * x[5];
  dx[2] = x[3];
  dx[3] = u[1] / p.Iyy + p.a2() * x[1] * x[5];
  dx[4] = x[5];
  dx[5] = u[2] / p.Izz + p.a3() * x[1] * x[3];
  return dx;
}

Eigen::Vector4d rotor_speeds_squared(const VehicleParams& p, const Vec3& u) {
  Eigen::Matrix<double, 3, 4> M;
  const double kl = p.k * p.l, kt = p.k * p.lambda_tr;
  M << kl, -kl, kl, -kl,  //
      kl, kl, -kl, -kl,   //
      kt, -kt, -kt, kt;
  // M has full row rank, so M' (M M')^-1 u is the minimum-norm exact solution.
  return M.transpose() * (M * M.transpose()).ldlt().solve(u);
}

Vec6 rk4_advance(const VehicleParams& p, const Vec6& x0, const Vec3& u, double dt, int substeps) {
  Vec6 x = x0;
  const double h = dt / substeps;
  for (int i = 0; i < substeps; ++i) {
    const Vec6 k1 = attitude_rhs(p, x, u);
    const Vec6 k2 = attitude_rhs(p, x + 0.5 * h * k1, u);
    const Vec6 k3 = attitude_rhs(p, x + 0.5 * h * k2, u);
    const Vec6 k4 = attitude_rhs(p, x + h * k3, u);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

std::array<double, 2> premises(const Vec6& x) { return {x[1], x[5]}; }

Memberships memberships(const PremiseBounds& b, const Vec6& x) {
  Memberships m;
  m.theta = premises(x);
  std::array<double, 2> f0{};  // weight of the lower vertex per premise
  for (int p = 0; p < 2; ++p) {
    const double th = std::clamp(m.theta[p], b.lo[p], b.hi[p]);
    m.clamped[p] = th != m.theta[p];
    f0[p] = (b.hi[p] - th) / (b.hi[p] - b.lo[p]);
  }
  const double f1a = 1.0 - f0[0], f1b = 1.0 - f0[1];
  m.mu = {f0[0] * f0[1], f0[0] * f1b, f1a * f0[1], f1a * f1b};
  return m;
}

Mat6 lpv_state_matrix(const VehicleParams& p, double theta1, double theta2) {
  Mat6 A = Mat6::Zero();
  A(0, 1) = A(2, 3) = A(4, 5) = 1.0;
  A(1, 3) = p.a1() * theta2;  // phi_ddot   gets a1 * psi_dot * theta_dot
  A(3, 5) = p.a2() * theta1;  // theta_ddot gets a2 * phi_dot * psi_dot
  A(5, 3) = p.a3() * theta1;  // psi_ddot   gets a3 * phi_dot * theta_dot
  return A;
}

LinearModel lpv_model(const VehicleParams& p, double theta1, double theta2) {
  LinearModel m;
  m.A = lpv_state_matrix(p, theta1, theta2);
  m.B(1, 0) = 1.0 / p.Ixx;
  m.B(3, 1) = 1.0 / p.Iyy;
  m.B(5, 2) = 1.0 / p.Izz;
  m.C(0, 0) = m.C(1, 2) = m.C(2, 4) = 1.0;
  return m;
}

std::array<double, 2> vertex_premises(const PremiseBounds& b, int region) {
  if (region < 0 || region >= 4) throw std::out_of_range("vertex_premises: region index " + std::to_string(region));
  const bool hi1 = region >= 2, hi2 = region % 2 == 1;
  return {hi1 ? b.hi[0] : b.lo[0], hi2 ? b.hi[1] : b.lo[1]};
}

std::array<LinearModel, 4> vertex_models(const VehicleParams& p, const PremiseBounds& b) {
  std::array<LinearModel, 4> out;
  for (int j = 0; j < 4; ++j) {
    const auto th = vertex_premises(b, j);
    out[j] = lpv_model(p, th[0], th[1]);
  }
  return out;
}

}  // namespace tsmpc::qtw
