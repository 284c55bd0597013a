#include "control/ts_model.hpp"

#include "model/evaluator.hpp"
#include "model/model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tsmpc::control {

MembershipMap::MembershipMap(const model::Model& m)
    : m_(&m), f_(std::make_unique<model::Evaluator>(m)), z_(Eigen::VectorXd::Zero(m.np())) {
  if (m.np() != 2 || m.nv() != kRegions)
    throw std::invalid_argument("memberships: model '" + m.name() + "' has " + std::to_string(m.np()) +
                                " premises; the loop carries 2 (" + std::to_string(kRegions) + " regions)");
}
MembershipMap::~MembershipMap() = default;
MembershipMap::MembershipMap(MembershipMap&&) noexcept = default;
MembershipMap& MembershipMap::operator=(MembershipMap&&) noexcept = default;

Memberships MembershipMap::operator()(const Vec6& x) const {
  Memberships m;
  f_->premise_values(x, z_);
  const model::Clamped c = m_->weights(z_, m.mu);
  for (int p = 0; p < 2; ++p) {
    m.theta[p] = z_[p];
    m.clamped[p] = c[static_cast<std::size_t>(p)];
  }
  return m;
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
  if (region < 0 || region >= kRegions)
    throw std::out_of_range("vertex_premises: region index " + std::to_string(region));
  const bool hi1 = region >= 2, hi2 = region % 2 == 1;
  return {hi1 ? b.hi[0] : b.lo[0], hi2 ? b.hi[1] : b.lo[1]};
}

std::array<LinearModel, kRegions> vertex_models(const VehicleParams& p, const PremiseBounds& b) {
  std::array<LinearModel, kRegions> out;
  for (int j = 0; j < kRegions; ++j) {
    const auto th = vertex_premises(b, j);
    out[j] = lpv_model(p, th[0], th[1]);
  }
  return out;
}

void validate(const PremiseBounds& b) {
  for (int p = 0; p < 2; ++p) {
    const std::string key = "premises.theta" + std::to_string(p + 1);
    if (!std::isfinite(b.lo[p]) || !std::isfinite(b.hi[p]))
      throw std::invalid_argument(key + ": bounds must be finite");
    if (!(b.lo[p] < b.hi[p]))
      throw std::invalid_argument(key + ": lower bound must be < upper bound");
  }
}

}  // namespace tsmpc::control
