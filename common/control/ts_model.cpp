#include "control/ts_model.hpp"

#include "model/evaluator.hpp"

#include <span>

namespace tsmpc::control {

MembershipMap::MembershipMap(const model::Model& m) : m_(&m), f_(std::make_unique<model::Evaluator>(m)) {}
MembershipMap::~MembershipMap() = default;
MembershipMap::MembershipMap(MembershipMap&&) noexcept = default;
MembershipMap& MembershipMap::operator=(MembershipMap&&) noexcept = default;

Memberships MembershipMap::operator()(const StateVec& x) const {
  Memberships m;
  m.theta.resize(m_->np());
  m.mu.resize(m_->nv());
  f_->premise_values(x, m.theta);
  m.clamped = m_->weights(m.theta, std::span<double>(m.mu.data(), static_cast<std::size_t>(m.mu.size())));
  return m;
}

}  // namespace tsmpc::control
