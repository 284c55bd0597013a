#pragma once
// Comparisons of the model-sized Eigen vectors and matrices (control/types.hpp) with each other and
// with fixed-size ones, sizes first: Eigen's operator== does not check sizes in a release build
// (a vector of size 0 would compare equal to anything), so every test compares through these.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <sstream>

namespace tsmpc::test {

/// Same shape and every entry equal (bit for bit; NaN never equals).
template <typename A, typename B>
::testing::AssertionResult Same(const Eigen::DenseBase<A>& a, const Eigen::DenseBase<B>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return ::testing::AssertionFailure() << "shapes differ: " << a.rows() << " x " << a.cols() << " and " << b.rows()
                                         << " x " << b.cols();
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!(a.derived().coeff(i, j) == b.derived().coeff(i, j))) {
        std::ostringstream s;
        s << "entry (" << i << ", " << j << "): " << a.derived().coeff(i, j) << " != " << b.derived().coeff(i, j);
        if (a.cols() == 1) s << "\n  " << a.derived().transpose() << "\n  " << b.derived().transpose();
        return ::testing::AssertionFailure() << s.str();
      }
  return ::testing::AssertionSuccess();
}

/// Same shape and max |a - b| < tol.
template <typename A, typename B>
::testing::AssertionResult Near(const Eigen::DenseBase<A>& a, const Eigen::DenseBase<B>& b, double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return ::testing::AssertionFailure() << "shapes differ: " << a.rows() << " x " << a.cols() << " and " << b.rows()
                                         << " x " << b.cols();
  double worst = 0.0;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      worst = std::max(worst, std::abs(a.derived().coeff(i, j) - b.derived().coeff(i, j)));
  if (worst < tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max |a - b| = " << worst << ", not < " << tol;
}

/// A vector of these values.
inline Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double d : v) r[i++] = d;
  return r;
}

}  // namespace tsmpc::test
