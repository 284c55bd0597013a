#include "control/plant_spec.hpp"

#include "model/model.hpp"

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

std::vector<std::pair<std::string, double>> PlantSpec::simulated(const model::Model& nominal) const {
  std::vector<std::pair<std::string, double>> out;
  for (const auto& p : nominal.parameters()) {
    const auto o = parameters.find(p.name);
    const auto f = scale.find(p.name);
    if (o == parameters.end() && (f == scale.end() || f->second == 1.0)) continue;
    const double v = o == parameters.end() ? p.value : o->second;
    out.emplace_back(p.name, f == scale.end() ? v : v * f->second);
  }
  return out;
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
  bool unscaled = true;
  for (const auto& [name, f] : scale) unscaled = unscaled && f == 1.0;
  return parameters.empty() && unscaled && actuator.delay_steps == 0 && actuator.lag_s == 0.0 && !disturbed() &&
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
  for (const auto& [name, v] : s.parameters)
    if (!std::isfinite(v)) bad("plant.parameters." + name, "must be finite");
  for (const auto& [name, f] : s.scale) positive(f, "plant.scale." + name);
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

void validate(const PlantSpec& s, const model::Model& m) {
  validate(s);
  auto sized = [](const auto& v, int n, const std::string& key, const char* what) {
    if (v.size() != n)
      bad(key, "must have " + std::to_string(n) + (n == 1 ? " entry" : " entries") + " (one per " + what + "), got " + std::to_string(v.size()));
  };
  for (std::size_t i = 0; i < s.disturbances.size(); ++i) {
    const auto& d = s.disturbances[i];
    const std::string k = "disturbances[" + std::to_string(i) + "]";
    switch (d.kind) {
      case DisturbanceKind::Step: sized(d.torque, m.nu(), k + ".torque", "input"); break;
      case DisturbanceKind::Sine: sized(d.amplitude, m.nu(), k + ".amplitude", "input"); break;
      case DisturbanceKind::Gust: sized(d.sigma, m.nu(), k + ".sigma", "input"); break;
    }
  }
  // Empty sensor vectors: no noise, no bias.
  if (s.sensors.noise_sigma.size()) sized(s.sensors.noise_sigma, m.nx(), "sensors.noise_sigma", "state");
  if (s.sensors.bias.size()) sized(s.sensors.bias, m.nx(), "sensors.bias", "state");
}

}  // namespace tsmpc::control
