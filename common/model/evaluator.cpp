#include "model/evaluator.hpp"

#include <algorithm>
#include <cmath>

#include "model/checks.hpp"
#include "model/program.hpp"

namespace tsmpc::model {

Evaluator::Evaluator(const Model& m, const std::vector<std::pair<std::string, double>>& values)
    : nx_(m.nx()), nu_(m.nu()), np_(m.np()) {
  ModelDescription d = m.description();
  for (const auto& [name, value] : values) {
    const auto it = std::find_if(d.parameters.begin(), d.parameters.end(),
                                 [&](const Parameter& p) { return p.name == name; });
    if (it == d.parameters.end())
      throw ModelError(m.source() + ": parameters." + name + ": the model has no such parameter");
    if (!std::isfinite(value))
      throw ModelError(m.source() + ": parameters." + name + ": " + checks::number(value) +
                       " is not a finite number");
    it->value = value;
  }
  parameters_ = d.parameters;
  program_ = std::make_unique<Program>(d, Program::Parts::per_step);
}

Evaluator::~Evaluator() = default;
Evaluator::Evaluator(Evaluator&&) noexcept = default;
Evaluator& Evaluator::operator=(Evaluator&&) noexcept = default;

double Evaluator::parameter(const std::string& name) const {
  for (const auto& p : parameters_)
    if (p.name == name) return p.value;
  throw ModelError("parameters." + name + ": no such parameter");
}

void Evaluator::rhs(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                    Eigen::Ref<Eigen::VectorXd> dx) const {
  program_->rhs(x, u, dx);
}

void Evaluator::premise_values(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> z) const {
  program_->premises(x, z);
}

}  // namespace tsmpc::model
