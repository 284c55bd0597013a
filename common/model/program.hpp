#pragma once
// Internal to tsmpc_model: a model's compiled expressions and the doubles they read. The slots
// are one heap block laid out [x | u | parameters | z]; each evaluation copies its arguments into
// them and runs the bytecode, so nothing allocates after construction. The parameters are
// compiled in as constants: a Program is built for one set of parameter values. The block never moves, so
// the addresses the bytecode holds stay valid for the Program's life (it is neither copied nor
// moved: Model owns it through a unique_ptr and recompiles for a copy).
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "model/expression.hpp"
#include "model/model.hpp"

namespace tsmpc::model {

class Program {
 public:
  /// What is compiled: everything, or only what runs each step (dynamics, outputs, premises).
  enum class Parts { all, per_step };
  /// Compiles the expressions of `d` (whose names and sizes are already validated). Throws
  /// std::invalid_argument "KEY: what" for an expression it refuses.
  explicit Program(const ModelDescription& d, Parts parts = Parts::all);
  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;

  void rhs(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dx) const;
  void premises(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> z) const;
  void outputs(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const;
  void state_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> A) const;
  void input_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> B) const;

 private:
  double* slot(Kind k) const { return slots_.get() + offset_[static_cast<unsigned>(k)]; }
  void load(Kind k, const Eigen::Ref<const Eigen::VectorXd>& v) const;
  static void evaluate(const std::vector<Expression>& e, Eigen::Ref<Eigen::VectorXd> out);
  static void evaluate(const std::vector<Expression>& e, Eigen::Ref<Eigen::MatrixXd> out);

  int offset_[4] = {};  // per Kind
  std::unique_ptr<double[]> slots_;
  std::vector<Symbol> symbols_;
  std::vector<Expression> dynamics_, outputs_, premises_, a_, b_;  // a_, b_ row-major
};

}  // namespace tsmpc::model
