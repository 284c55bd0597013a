#pragma once
// The Takagi-Sugeno model the loop uses: the memberships of a state (MembershipMap, from the
// model file's premises and sector nonlinearity, model::Model::weights) and the fixed-size types
// the loop carries. Below them, the quad-tilt-wing's decomposition written by hand (paper sec.
// IV-A/B, reference sec. 2: premises theta1 = phi_dot, theta2 = psi_dot, four vertex models, eq.
// (25)-(27)): the independent oracle the tests hold the model file's derivation to.
#include <array>
#include <memory>

#include <Eigen/Core>

#include "control/types.hpp"
#include "control/vehicle.hpp"

namespace tsmpc::model {
class Model;
class Evaluator;
}  // namespace tsmpc::model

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

/// The estimator's map x -> Memberships for a model (premises z(x), then the vertices' weights,
/// a premise outside its sector clamped and reported). One per thread (it evaluates the model's
/// premises through its own model::Evaluator); the model must outlive it.
class MembershipMap {
 public:
  /// Not real-time: compiles the model's premises.
  explicit MembershipMap(const model::Model& m);
  ~MembershipMap();
  MembershipMap(MembershipMap&&) noexcept;
  MembershipMap& operator=(MembershipMap&&) noexcept;
  /// Real-time: no allocation, no throw.
  Memberships operator()(const Vec6& x) const;

 private:
  const model::Model* m_;
  std::unique_ptr<model::Evaluator> f_;
  mutable Eigen::VectorXd z_;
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
