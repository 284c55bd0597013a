#include "model/model.hpp"

#include <algorithm>
#include <cmath>

#include "model/checks.hpp"
#include "model/program.hpp"
#include "model/sha256.hpp"

namespace tsmpc::model {

void validate(const ModelDescription& d) {
  try {
    checks::validate(d);
  } catch (const std::invalid_argument& e) {
    throw ModelError(d.source + ": " + e.what());
  }
}

Model::Model(ModelDescription d, CheckOptions options) : d_(std::move(d)), options_(std::move(options)) {
  try {
    checks::validate(d_);
    program_ = std::make_unique<Program>(d_);
    derive();
  } catch (const std::invalid_argument& e) {
    refuse(e);
  }
  sha256_ = sha256_hex(d_.text);
}

// A copy compiles its own bytecode: the original's holds the addresses of the original's slots.
Model::Model(const Model& o)
    : d_(o.d_), options_(o.options_), sha256_(o.sha256_), program_(std::make_unique<Program>(d_)), C_(o.C_),
      vertices_(o.vertices_) {}

Model& Model::operator=(const Model& o) {
  if (this != &o) *this = Model(o);
  return *this;
}

Model::Model(Model&&) noexcept = default;
Model& Model::operator=(Model&&) noexcept = default;
Model::~Model() = default;

void Model::refuse(const std::exception& e) const { throw ModelError(d_.source + ": " + e.what()); }

void Model::derive() {
  checks::premises_vary(*program_, d_, options_);
  C_ = checks::output_matrix(*program_, d_, options_);
  vertices_.assign(static_cast<std::size_t>(nv()), {});
  for (int j = 0; j < nv(); ++j) {
    Vertex& v = vertices_[static_cast<std::size_t>(j)];
    v.z.resize(np());
    for (int i = 0; i < np(); ++i) {
      const bool upper = (j >> (np() - 1 - i)) & 1;  // premise 0 is the most significant bit
      v.z[i] = upper ? d_.premises[static_cast<std::size_t>(i)].max : d_.premises[static_cast<std::size_t>(i)].min;
    }
    v.A = state_matrix(v.z);
    v.B = input_matrix(v.z);
  }
  checks::vertices_finite(vertices_);
  checks::exactness(*program_, d_, options_);
}

double Model::parameter(const std::string& name) const {
  for (const auto& p : d_.parameters)
    if (p.name == name) return p.value;
  throw ModelError(d_.source + ": parameters." + name + ": no such parameter");
}

void Model::set_parameter(const std::string& name, double value) {
  const auto it = std::find_if(d_.parameters.begin(), d_.parameters.end(),
                               [&](const Parameter& p) { return p.name == name; });
  if (it == d_.parameters.end()) throw ModelError(d_.source + ": parameters." + name + ": no such parameter");
  const double old = it->value;
  const auto assign = [&](double v) {  // parameters are compiled in: a new value, a new program
    it->value = v;
    program_ = std::make_unique<Program>(d_);
  };
  const std::string with = "with parameters." + name + " = " + checks::number(value) + ": ";
  if (!std::isfinite(value)) throw ModelError(d_.source + ": " + with + "not a finite number");
  assign(value);
  try {
    derive();
  } catch (const std::invalid_argument& e) {
    assign(old);
    derive();  // passed with the old value before
    throw ModelError(d_.source + ": " + with + e.what());
  }
}

void Model::rhs(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                Eigen::Ref<Eigen::VectorXd> dx) const {
  program_->rhs(x, u, dx);
}

void Model::premise_values(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> z) const {
  program_->premises(x, z);
}

void Model::state_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> A) const {
  program_->state_matrix(z, A);
}

void Model::input_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> B) const {
  program_->input_matrix(z, B);
}

void Model::output_values(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const {
  program_->outputs(x, y);
}

Eigen::VectorXd Model::rhs(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
  Eigen::VectorXd dx(nx());
  rhs(x, u, dx);
  return dx;
}

Eigen::VectorXd Model::premise_values(const Eigen::VectorXd& x) const {
  Eigen::VectorXd z(np());
  premise_values(x, z);
  return z;
}

Eigen::MatrixXd Model::state_matrix(const Eigen::VectorXd& z) const {
  Eigen::MatrixXd A(nx(), nx());
  state_matrix(z, A);
  return A;
}

Eigen::MatrixXd Model::input_matrix(const Eigen::VectorXd& z) const {
  Eigen::MatrixXd B(nx(), nu());
  input_matrix(z, B);
  return B;
}

Clamped Model::weights(const Eigen::Ref<const Eigen::VectorXd>& z, std::span<double> mu) const {
  if (z.size() != np() || static_cast<int>(mu.size()) != nv())
    throw std::invalid_argument("weights: " + std::to_string(z.size()) + " premises and " +
                                std::to_string(mu.size()) + " weights given, the model has " + std::to_string(np()) +
                                " and " + std::to_string(nv()));
  Clamped clamped;
  mu[0] = 1.0;
  // Premise i doubles the weights so far: index j becomes 2j (its min) and 2j + 1 (its max), which
  // makes premise 0 the most significant bit. Descending j reads mu[j] before it is overwritten.
  for (int i = 0; i < np(); ++i) {
    const Premise& p = d_.premises[static_cast<std::size_t>(i)];
    const double zi = std::clamp(z[i], p.min, p.max);
    clamped[static_cast<std::size_t>(i)] = zi != z[i];
    const double f0 = (p.max - zi) / (p.max - p.min), f1 = 1.0 - f0;
    for (std::size_t j = std::size_t{1} << i; j-- > 0;) {
      mu[2 * j + 1] = mu[j] * f1;
      mu[2 * j] = mu[j] * f0;
    }
  }
  return clamped;
}

void Model::check_exactness(const CheckOptions& options) const {
  try {
    checks::exactness(*program_, d_, options);
  } catch (const std::invalid_argument& e) {
    refuse(e);
  }
}

}  // namespace tsmpc::model
