#pragma once
// The plant as simulated: the model's nonlinear dynamics f(x, u) with the PlantSpec's mismatch,
// actuator delay and lag, disturbances at the inputs and sensor errors, one sample at a time. The one
// plant of the project: the in-process loop (closed_loop.hpp), the plant service
// (loop/plant_model.hpp) and the campaigns run this class, so a seeded perturbed scenario gives
// the same numbers bit for bit wherever it runs. It owns its random generators (gusts, sensors).
//
// Sample k covers scenario time [t_k, t_k + Ts), t_k = k Ts. sample() is what exists at t_k:
// the true state, the measurement the loop receives, and the disturbance torque at t_k.
// advance(u) applies the command of sample k and integrates to t_{k+1} with CVODE: step
// disturbances take effect at their own time (the integrator stops there), sines are functions of
// the integrator's time, the gust g(k) is held over the sample, the lag state is part of the ODE.
// With a nominal PlantSpec the integration is CvodePlant::advance, as it always was.
#include <memory>
#include <vector>

#include "control/plant.hpp"
#include "control/plant_spec.hpp"

namespace tsmpc::model {
struct Parameter;
}

namespace tsmpc::control {

/// What the plant holds at sample instant t_k.
struct PlantSample {
  int step = 0;                     ///< k
  double t = 0.0;                   ///< t_k = k Ts
  StateVec x_true;       ///< x(k), what the plant does (indexes are computed on it)
  StateVec x_meas;       ///< x(k) + bias + n(k), what the loop receives
  InputVec disturbance;  ///< d(t_k): steps and sines at t_k plus the gust held over sample k, input units
  InputVec torque;       ///< actuator output at t_k (the delayed command, or the lag state)
};

class SimulatedPlant {
 public:
  /// Not real-time: builds the integrator and the generators, draws g(0) and n(0).
  /// nominal: the model (cfg.model); spec: what differs; x0, u_prev0 and Ts as given.
  SimulatedPlant(const model::Model& nominal, const PlantSpec& spec, const IntegratorSettings& integrator,
                 double Ts, const StateVec& x0, const InputVec& u_prev0);
  ~SimulatedPlant();
  SimulatedPlant(const SimulatedPlant&) = delete;
  SimulatedPlant& operator=(const SimulatedPlant&) = delete;

  /// The current sample (k = number of advance() calls so far).
  const PlantSample& sample() const { return s_; }
  /// The measurement of the previous sample (x_meas(k-1); x_meas(0) at k = 0): the loop's x(k-1).
  const StateVec& previous_measurement() const { return x_meas_prev_; }

  /// Applies u_cmd as the command of sample k, integrates to t_{k+1}, then draws the gust and
  /// the sensor noise of sample k+1. Throws std::invalid_argument on a non-finite command and
  /// std::runtime_error when CVODE fails (a plant fault: the state is then unusable).
  void advance(const InputVec& u_cmd);

  const std::vector<model::Parameter>& parameters() const;  ///< the simulated (mismatched) parameter values
  long integrator_steps() const;         ///< CVODE internal steps since construction

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  PlantSample s_;
  StateVec x_meas_prev_;
};

}  // namespace tsmpc::control
