#pragma once
// What the plant simulates when it is not the model: parameter mismatch, actuator delay and lag,
// disturbances at the inputs and sensor errors (reference model-and-scenario.md section 6). Plain
// data, read from the system YAML's `plant:`, `disturbances:` and `sensors:` keys
// (control/config.hpp). The controllers, the estimator and the tuners never read it: they use the
// nominal model. A default-constructed PlantSpec is the nominal plant, simulated exactly as without
// these keys.
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "control/types.hpp"

namespace tsmpc::model {
class Model;
}

namespace tsmpc::control {

/// Values of the model's parameters, by name.
using ParameterValues = std::map<std::string, double>;

/// Between the command and the vehicle.
struct ActuatorSpec {
  int delay_steps = 0;  ///< the torque applied over sample k is the command of sample k - delay_steps
  double lag_s = 0.0;   ///< first-order lag time constant T (T dtau/dt = u - tau) inside the ODE; 0 = none
};

enum class DisturbanceKind { Step, Sine, Gust };
const char* to_string(DisturbanceKind k);  ///< "step", "sine", "gust" (the YAML `kind`)

/// One entry of `disturbances:`, added at the plant's inputs in their units (for the quad-tilt-wing
/// a torque in N m; the key is `torque` for every model). The fields of the
/// other kinds are ignored.
///  step  torque from scenario time t on (also between samples: the integrator stops at t)
///  sine  amplitude * sin(2 pi frequency_hz (t' - t) + phase) for t' >= t, integrated as a sine
///  gust  per-axis Ornstein-Uhlenbeck, sampled at each sample instant and held over the sample:
///        g(k+1) = a g(k) + sigma sqrt(1 - a^2) w(k), a = exp(-Ts/tau_s), g(0) ~ N(0, sigma^2),
///        w from this gust's own NormalSource(seed) (control/noise.hpp)
struct Disturbance {
  DisturbanceKind kind = DisturbanceKind::Step;
  double t = 0.0;                  ///< step, sine: start time, s
  InputVec torque;                 ///< step: per input, in its unit
  InputVec amplitude;              ///< sine: per input
  double frequency_hz = 1.0;       ///< sine: Hz, > 0
  double phase = 0.0;              ///< sine: rad
  InputVec sigma;                  ///< gust: stationary standard deviation per input, >= 0
  double tau_s = 1.0;              ///< gust: correlation time, s, > 0
  std::uint64_t seed = 0;          ///< gust: generator seed
};

/// x_meas(k) = x(k) + bias + n(k), n(k) ~ N(0, diag(noise_sigma^2)).
struct SensorSpec {
  StateVec noise_sigma;  ///< per state, >= 0; empty: no noise
  StateVec bias;         ///< per state; empty: no bias
  std::uint64_t seed = 0;           ///< seeds the sensor generator
};

struct PlantSpec {
  ParameterValues parameters;  ///< `plant.parameters` (`plant.vehicle` too): values replacing the model's
  ParameterValues scale;       ///< `plant.scale`: factors of the parameters, applied after (1 = nominal)
  ActuatorSpec actuator;
  std::vector<Disturbance> disturbances;  ///< in YAML order (errors name disturbances[i])
  SensorSpec sensors;

  /// The parameter values the plant integrates: (override or the model's) times the scale, for
  /// the parameters that differ from the model's.
  std::vector<std::pair<std::string, double>> simulated(const model::Model& nominal) const;
  /// True when some disturbance acts (step, sine or gust with sigma != 0).
  bool disturbed() const;
  /// True when the plant is exactly the model: the simulation is bit for bit the nominal one.
  bool nominal() const;
};

/// Throws std::invalid_argument naming the key (plant.scale.Ixx, disturbances[2].sigma, ...) when a
/// value is out of range: a scale <= 0, a delay outside 0..kMaxDelaySteps, a negative lag or sigma,
/// a frequency or tau <= 0, anything not finite. The names are checked against the model where the
/// spec is read (control/config.hpp).
inline constexpr int kMaxDelaySteps = 10000;
void validate(const PlantSpec& spec);
/// The same, and the vectors sized for model m (disturbances per input, sensors per state).
void validate(const PlantSpec& spec, const model::Model& m);

}  // namespace tsmpc::control
