#pragma once
// IDL arrays <-> Eigen vectors (the messages carry std::array<double, N>, the control code Eigen).
// Per-step path: yes (both); fixed-size copies, no allocation.
#include <array>
#include <cstddef>

#include <Eigen/Core>

namespace tsmpc::loop {

template <int N>
Eigen::Matrix<double, N, 1> to_vec(const std::array<double, N>& a) {
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = a[static_cast<std::size_t>(i)];
  return v;
}
template <int N>
std::array<double, N> to_arr(const Eigen::Matrix<double, N, 1>& v) {
  std::array<double, N> a{};
  for (int i = 0; i < N; ++i) a[static_cast<std::size_t>(i)] = v[i];
  return a;
}

}  // namespace tsmpc::loop
