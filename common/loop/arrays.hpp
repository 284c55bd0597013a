#pragma once
// IDL arrays <-> Eigen vectors (the messages carry std::array<double, N>, the control code Eigen
// vectors sized by the model). The services refuse a model whose sizes are not the messages'
// (require_message_sizes), so every conversion here copies exactly N values.
// Per-step path: yes (both); fixed-size copies, no allocation.
#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "control/dimensions.hpp"
#include "model/model.hpp"

namespace tsmpc::loop {

template <int N>
Eigen::Matrix<double, N, 1> to_vec(const std::array<double, N>& a) {
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = a[static_cast<std::size_t>(i)];
  return v;
}
/// v has N entries (a model of the messages' sizes).
template <int N, class V>
std::array<double, N> to_arr(const V& v) {
  std::array<double, N> a{};
  for (int i = 0; i < N; ++i) a[static_cast<std::size_t>(i)] = v[i];
  return a;
}

/// Throws std::invalid_argument naming the model and both sets of sizes unless the model's states,
/// inputs, outputs and vertices are the messages' (control/dimensions.hpp, idl/tsmpc.idl).
inline void require_message_sizes(const model::Model& m) {
  using namespace tsmpc::control;
  if (m.nx() != kNx || m.nu() != kNu || m.ny() != kNy || m.nv() != kRegions || m.np() != 2)
    throw std::invalid_argument("model '" + m.name() + "' has " + std::to_string(m.nx()) + " states, " +
                                std::to_string(m.nu()) + " inputs, " + std::to_string(m.ny()) + " outputs and " +
                                std::to_string(m.nv()) + " vertices; the distributed loop carries " +
                                std::to_string(kNx) + ", " + std::to_string(kNu) + ", " + std::to_string(kNy) +
                                " and " + std::to_string(kRegions) + " (idl/tsmpc.idl; tsmpc-sim runs any model)");
}

}  // namespace tsmpc::loop
