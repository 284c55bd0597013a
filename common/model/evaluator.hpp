#pragma once
// What a model computes at every step, for one user: the right-hand side f(x, u) a plant
// integrates and the premises z(x) an estimator weighs, compiled from a Model for one thread,
// with parameter values of its own when the plant it simulates is not the model (plant.parameters,
// plant.scale). A Model's own evaluation serves set-up code; each plant, estimator or thread of a
// campaign builds its Evaluator, so nothing is shared between threads.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "model/model.hpp"

namespace tsmpc::model {

class Evaluator {
 public:
  /// Not real-time: compiles the model's dynamics, outputs and premises with the model's parameter
  /// values, `values` (name, value) replacing some. Throws ModelError naming the source and
  /// `parameters.NAME` for a name the model does not have or a value that is not finite.
  explicit Evaluator(const Model& m, const std::vector<std::pair<std::string, double>>& values = {});
  ~Evaluator();
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;
  Evaluator(Evaluator&&) noexcept;
  Evaluator& operator=(Evaluator&&) noexcept;

  int nx() const { return nx_; }
  int nu() const { return nu_; }
  int np() const { return np_; }
  /// The parameter values compiled in, in the model file's order.
  const std::vector<Parameter>& parameters() const { return parameters_; }
  double parameter(const std::string& name) const;

  /// dx/dt = f(x, u). Real-time: no allocation, no throw.
  void rhs(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dx) const;
  /// The premises z(x). Real-time: no allocation, no throw.
  void premise_values(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> z) const;

 private:
  int nx_ = 0, nu_ = 0, np_ = 0;
  std::vector<Parameter> parameters_;
  std::unique_ptr<Program> program_;
};

}  // namespace tsmpc::model
