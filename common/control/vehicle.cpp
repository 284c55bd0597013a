#include "control/vehicle.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace tsmpc::control {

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

void validate(const VehicleParams& p) {
  auto check = [](double v, const char* name) {
    if (!std::isfinite(v) || v <= 0.0)
      throw std::invalid_argument(std::string("vehicle.") + name + ": must be finite and > 0, got " +
                                  std::to_string(v));
  };
  check(p.Ixx, "Ixx");
  check(p.Iyy, "Iyy");
  check(p.Izz, "Izz");
  check(p.k, "k");
  check(p.l, "l");
  check(p.lambda_tr, "lambda_tr");
}

}  // namespace tsmpc::control
