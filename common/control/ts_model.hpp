#pragma once
// The Takagi-Sugeno model the loop uses: the linear models of its vertices and the memberships of
// a state (MembershipMap: the model file's premises z(x), then sector nonlinearity's weights,
// model::Model::weights), sized by the model.
#include <memory>

#include <Eigen/Core>

#include "control/types.hpp"
#include "model/model.hpp"

namespace tsmpc::model {
class Evaluator;
}  // namespace tsmpc::model

namespace tsmpc::control {

/// Continuous-time linear model x_dot = A x + B u, y = C x.
struct LinearModel {
  StateMat A;   ///< nx x nx
  InputMat B;   ///< nx x nu
  OutputMat C;  ///< ny x nx
};

/// Memberships of one state: what the estimator publishes and the blender uses.
struct Memberships {
  PremiseVec theta;        ///< premise values z(x) as measured (before clamping), np entries
  Weights mu;              ///< weights of the vertices (regions 1..V), in [0,1], summing to 1
  model::Clamped clamped;  ///< bit p: premise p was outside its sector and clamped
  bool outside() const { return clamped.any(); }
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
  /// Real-time: no allocation, no throw. x has the model's nx entries.
  Memberships operator()(const StateVec& x) const;

 private:
  const model::Model* m_;
  std::unique_ptr<model::Evaluator> f_;
};

}  // namespace tsmpc::control
