#pragma once
// Message vectors (the IDL's bounded sequences, std::vector<double>) <-> the control code's Eigen
// vectors, both sized by the model. Samples are validated against the model's sizes
// (tdds::invalid) before they are read, so a conversion copies exactly the model's values.
// Per-step path: yes (both); neither allocates once the message's vector has held that many
// values (the loop's messages are reused, see each class).
#include <cstdint>
#include <vector>

#include <tsmpc/dds/validate.hpp>

#include "model/model.hpp"

namespace tsmpc::loop {

/// A vector of the control code's types (StateVec, InputVec, ...), inline storage up to the limits.
template <class V>
V to_vec(const std::vector<double>& a) {
  V v(static_cast<Eigen::Index>(a.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = a[static_cast<std::size_t>(i)];
  return v;
}
/// Writes v into the message's vector `out` (its capacity reused).
template <class V>
void to_msg(std::vector<double>& out, const V& v) {
  out.resize(static_cast<std::size_t>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) out[static_cast<std::size_t>(i)] = v[i];
}

/// Gives a message's vectors the capacity of the largest model's, so that copying or taking a
/// sample into it never allocates (the loop's buffers are made once, then reused).
inline void reserve_largest(tsmpc::msg::PlantState& s) {
  using namespace tsmpc::model;
  for (auto* v : {&s.x(), &s.x_prev(), &s.x_true()}) v->reserve(kMaxStates);
  for (auto* v : {&s.u_prev(), &s.disturbance()}) v->reserve(kMaxInputs);
  for (auto* v : {&s.y_des(), &s.y()}) v->reserve(kMaxOutputs);
}
inline void reserve_largest(tsmpc::msg::Membership& m) {
  m.theta().reserve(tsmpc::model::kMaxPremises);
  m.mu().reserve(tsmpc::model::kMaxVertices);
}
inline void reserve_largest(tsmpc::msg::LocalControl& l) {
  l.u().reserve(tsmpc::model::kMaxInputs);
  l.du().reserve(tsmpc::model::kMaxInputs);
}
inline void reserve_largest(tsmpc::msg::Command& c) { c.u().reserve(tsmpc::model::kMaxInputs); }

/// y = C x over the nonzero coefficients of C only, so a state an output does not depend on
/// cannot make it NaN (0 * NaN). Per-step path: yes (no allocation).
template <class X, class Y>
void outputs_of(const Eigen::MatrixXd& C, const X& x, Y& y) {
  y.resize(C.rows());
  for (Eigen::Index i = 0; i < C.rows(); ++i) {
    double s = 0.0;
    for (Eigen::Index j = 0; j < C.cols(); ++j)
      if (C(i, j) != 0.0) s += C(i, j) * x[j];
    y[i] = s;
  }
}

/// The sizes every loop sample of model m carries.
inline dds::MessageSizes message_sizes(const model::Model& m) {
  return {.states = static_cast<std::uint32_t>(m.nx()),
          .inputs = static_cast<std::uint32_t>(m.nu()),
          .outputs = static_cast<std::uint32_t>(m.ny()),
          .premises = static_cast<std::uint32_t>(m.np()),
          .vertices = static_cast<std::uint32_t>(m.nv())};
}

}  // namespace tsmpc::loop
