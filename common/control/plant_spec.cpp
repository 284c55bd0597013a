#include "control/plant_spec.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace tsmpc::control {

const char* to_string(DisturbanceKind k) {
  switch (k) {
    case DisturbanceKind::Step: return "step";
    case DisturbanceKind::Sine: return "sine";
    case DisturbanceKind::Gust: return "gust";
  }
  return "?";
}

VehicleParams PlantSpec::simulated(const VehicleParams& nominal) const {
  VehicleParams p = vehicle ? *vehicle : nominal;
  p.Ixx *= scale.Ixx;
  p.Iyy *= scale.Iyy;
  p.Izz *= scale.Izz;
  p.k *= scale.k;
  p.l *= scale.l;
  p.lambda_tr *= scale.lambda_tr;
  return p;
}

bool PlantSpec::disturbed() const {
  for (const auto& d : disturbances) {
    if (d.kind == DisturbanceKind::Step && (d.torque.array() != 0).any()) return true;
    if (d.kind == DisturbanceKind::Sine && (d.amplitude.array() != 0).any()) return true;
    if (d.kind == DisturbanceKind::Gust && (d.sigma.array() != 0).any()) return true;
  }
  return false;
}

bool PlantSpec::nominal() const {
  const PlantScale one;
  const bool unscaled = scale.Ixx == one.Ixx && scale.Iyy == one.Iyy && scale.Izz == one.Izz && scale.k == one.k &&
                        scale.l == one.l && scale.lambda_tr == one.lambda_tr;
  return !vehicle && unscaled && actuator.delay_steps == 0 && actuator.lag_s == 0.0 && !disturbed() &&
         (sensors.noise_sigma.array() == 0).all() && (sensors.bias.array() == 0).all();
}

namespace {
[[noreturn]] void bad(const std::string& key, const std::string& what) { throw std::invalid_argument(key + ": " + what); }

template <typename V>
void finite(const V& v, const std::string& key) {
  if (!v.allFinite()) bad(key, "must be finite");
}
template <typename V>
void non_negative(const V& v, const std::string& key) {
  finite(v, key);
  if ((v.array() < 0).any()) bad(key, "must be >= 0");
}
void positive(double v, const std::string& key) {
  if (!std::isfinite(v) || !(v > 0)) bad(key, "must be finite and > 0, got " + std::to_string(v));
}
}  // namespace

void validate(const PlantSpec& s) {
  if (s.vehicle) {
    try {
      validate(*s.vehicle);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("plant.") + e.what());  // "plant.vehicle.Ixx: ..."
    }
  }
  positive(s.scale.Ixx, "plant.scale.Ixx");
  positive(s.scale.Iyy, "plant.scale.Iyy");
  positive(s.scale.Izz, "plant.scale.Izz");
  positive(s.scale.k, "plant.scale.k");
  positive(s.scale.l, "plant.scale.l");
  positive(s.scale.lambda_tr, "plant.scale.lambda_tr");
  if (s.actuator.delay_steps < 0 || s.actuator.delay_steps > kMaxDelaySteps)
    bad("plant.actuator.delay_steps", "must be in 0.." + std::to_string(kMaxDelaySteps) + ", got " +
                                          std::to_string(s.actuator.delay_steps));
  if (!std::isfinite(s.actuator.lag_s) || s.actuator.lag_s < 0)
    bad("plant.actuator.lag_s", "must be finite and >= 0, got " + std::to_string(s.actuator.lag_s));
  for (std::size_t i = 0; i < s.disturbances.size(); ++i) {
    const auto& d = s.disturbances[i];
    const std::string k = "disturbances[" + std::to_string(i) + "]";
    switch (d.kind) {
      case DisturbanceKind::Step:
        if (!std::isfinite(d.t)) bad(k + ".t", "must be finite");
        finite(d.torque, k + ".torque");
        break;
      case DisturbanceKind::Sine:
        if (!std::isfinite(d.t)) bad(k + ".t", "must be finite");
        finite(d.amplitude, k + ".amplitude");
        positive(d.frequency_hz, k + ".frequency_hz");
        if (!std::isfinite(d.phase)) bad(k + ".phase", "must be finite");
        break;
      case DisturbanceKind::Gust:
        non_negative(d.sigma, k + ".sigma");
        positive(d.tau_s, k + ".tau_s");
        break;
    }
  }
  non_negative(s.sensors.noise_sigma, "sensors.noise_sigma");
  finite(s.sensors.bias, "sensors.bias");
}

}  // namespace tsmpc::control
