#pragma once
// A plant described as data (a model file, docs/models.md): its sizes, names and units, the
// nonlinear right-hand side dx/dt = f(x, u) it simulates, its premises z(x), its quasi-LPV form
// dx/dt = A(z) x + B(z) u, the output matrix C, and the Takagi-Sugeno model sector nonlinearity
// derives from them (2^p vertex models and their membership weights). Everything is checked when
// the model is built; a Model that exists is one the controllers can use.
#include <Eigen/Core>
#include <bitset>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "model/limits.hpp"

namespace tsmpc::model {

/// A refused model: "SOURCE: KEY: what", KEY the dotted path of the offending entry.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct State {
  std::string name, unit;
  double min = 0.0, max = 0.0;  ///< physical range: where the exactness check samples
};
struct Input {
  std::string name, unit;
};
struct Output {
  std::string name, unit, expr;
};
struct Parameter {
  std::string name;
  double value = 0.0;
};
struct Premise {
  std::string name, expr;
  double min = 0.0, max = 0.0;  ///< the sector: the T-S model is exact for z in [min, max]
};

/// The model file as written, before anything is compiled or checked.
struct ModelDescription {
  std::string name;
  std::vector<State> states;
  std::vector<Input> inputs;
  std::vector<Output> outputs;
  std::vector<Parameter> parameters;           ///< in the file's order
  std::vector<std::string> dynamics;           ///< dx_i/dt in the states' order
  std::vector<Premise> premises;
  std::vector<std::vector<std::string>> A, B;  ///< quasi_lpv, row by row
  std::string source;                          ///< the file (or a label), first in every error
  std::string text;                            ///< the file's bytes ("" when not from a file)
};

/// How the numerical checks at load sample (the exactness check and its neighbours).
struct CheckOptions {
  Eigen::VectorXd u_min, u_max;  ///< input bounds of the samples; empty: [-1, 1] for each input
  int points = 1000;             ///< sample points with every premise inside its sector
  std::uint64_t seed = 1;        ///< std::mt19937_64 seed: the same points on every run
};

/// Vertex j of the T-S model: the premises at their bounds, and the local model (A_j, B_j) there.
struct Vertex {
  Eigen::VectorXd z;
  Eigen::MatrixXd A, B;
};

/// Bit i set: premise i was outside [min, max] and its weight was computed at the bound.
using Clamped = std::bitset<kMaxPremises>;

class Program;

/// The description's names, sizes (within model/limits.hpp), matrices' shapes and numbers, before
/// anything is compiled (what Model checks first). Throws ModelError "SOURCE: KEY: what".
void validate(const ModelDescription& d);

/// Not thread-safe: evaluation writes its arguments into storage the compiled expressions read.
/// Copy a Model per thread (a copy recompiles its expressions onto its own storage).
class Model {
 public:
  /// Validates, compiles and checks. Throws ModelError naming the source, the key and the values.
  explicit Model(ModelDescription d, CheckOptions options = {});
  Model(const Model& other);
  Model& operator=(const Model& other);
  Model(Model&&) noexcept;
  Model& operator=(Model&&) noexcept;
  ~Model();

  const std::string& name() const { return d_.name; }
  int nx() const { return static_cast<int>(d_.states.size()); }   ///< states
  int nu() const { return static_cast<int>(d_.inputs.size()); }   ///< inputs
  int ny() const { return static_cast<int>(d_.outputs.size()); }  ///< outputs
  int np() const { return static_cast<int>(d_.premises.size()); }  ///< premises p
  int nv() const { return 1 << np(); }                             ///< vertices V = 2^p

  const std::vector<State>& states() const { return d_.states; }
  const std::vector<Input>& inputs() const { return d_.inputs; }
  const std::vector<Output>& outputs() const { return d_.outputs; }
  const std::vector<Premise>& premises() const { return d_.premises; }
  const std::vector<Parameter>& parameters() const { return d_.parameters; }  ///< current values
  const ModelDescription& description() const { return d_; }
  const std::string& source() const { return d_.source; }
  const std::string& text() const { return d_.text; }
  const std::string& sha256() const { return sha256_; }  ///< of text(), lower-case hex
  const CheckOptions& check_options() const { return options_; }

  double parameter(const std::string& name) const;
  /// Sets parameter `name` (plant.parameters.P; plant.scale.P is value * parameter(P)), then
  /// re-derives C and the vertices and re-runs every check. On a refusal the model is unchanged.
  void set_parameter(const std::string& name, double value);

  /// dx/dt = f(x, u). No allocation.
  void rhs(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dx) const;
  /// The premises z(x). No allocation.
  void premise_values(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> z) const;
  /// A(z) (nx x nx) and B(z) (nx x nu) of the quasi-LPV form. No allocation.
  void state_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> A) const;
  void input_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> B) const;
  /// The outputs as their expressions compute them (C x within the checks' tolerance).
  void output_values(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const;

  // The same, allocating their results: for set-up code and tests.
  Eigen::VectorXd rhs(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
  Eigen::VectorXd premise_values(const Eigen::VectorXd& x) const;
  Eigen::MatrixXd state_matrix(const Eigen::VectorXd& z) const;
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd& z) const;

  const Eigen::MatrixXd& C() const { return C_; }  ///< ny x nx, the gradient of the outputs

  /// The T-S model: vertex j takes premise i (0-based here, i = 0 the most significant bit of j)
  /// at its min when the bit is 0 and at its max when it is 1.
  const std::vector<Vertex>& vertices() const { return vertices_; }
  /// Membership weights of the vertices at premises z (size np) into mu (size nv): products of
  /// F0 = (max - z)/(max - min) for a premise at its min and F1 = 1 - F0 at its max, with z
  /// clamped to [min, max]; returns the premises that were clamped. No allocation.
  Clamped weights(const Eigen::Ref<const Eigen::VectorXd>& z, std::span<double> mu) const;

  /// The exactness check at load, again with other input bounds (a scenario's): throws ModelError.
  void check_exactness(const CheckOptions& options) const;

 private:
  void derive();
  [[noreturn]] void refuse(const std::exception& e) const;

  ModelDescription d_;
  CheckOptions options_;
  std::string sha256_;
  std::unique_ptr<Program> program_;
  Eigen::MatrixXd C_;
  std::vector<Vertex> vertices_;
};

}  // namespace tsmpc::model
