#pragma once
// The nonlinear plant, dx/dt = f(x, u) of a model file (model::Evaluator), integrated with
// SUNDIALS CVODE over one sample with the command held (zero-order hold). Each sample restarts the integrator (CVodeReInit) because the input jumps at
// sample boundaries; this also makes x(k+1) a function of (x(k), u(k)) only, so the in-process
// loop and the plant service produce bit-identical trajectories.
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "control/types.hpp"

namespace tsmpc::model {
class Model;
}

namespace tsmpc::control {

/// CVODE settings. Adams-Moulton with fixed-point iteration: the attitude model is not stiff.
struct IntegratorSettings {
  double rtol = 1e-10;       ///< relative tolerance
  double atol = 1e-12;       ///< absolute tolerance
  long max_steps = 100000;   ///< internal steps per sample before CVODE gives up
};

class CvodePlant {
 public:
  /// Not real-time: compiles the model's f (with `values` replacing some of its parameters) and
  /// creates the SUNDIALS context, vector and integrator.
  explicit CvodePlant(const model::Model& m, const IntegratorSettings& settings = {},
                      const std::vector<std::pair<std::string, double>>& values = {});
  ~CvodePlant();
  CvodePlant(const CvodePlant&) = delete;
  CvodePlant& operator=(const CvodePlant&) = delete;

  /// Integrates x_dot = f(x, u) from x over [0, dt] with u held. Throws std::runtime_error with
  /// CVODE's flag when the integration fails (a plant fault, not a recoverable condition).
  /// x has the model's nx entries and u its nu (std::invalid_argument otherwise).
  StateVec advance(const StateVec& x, const InputVec& u, double dt);

  long total_steps() const;  ///< CVODE internal steps since construction (diagnostics)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tsmpc::control
