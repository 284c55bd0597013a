#pragma once
// The default scenario's system configuration, as the deployment loads it, and its model
// (deploy/models/qtw.yaml) with the hand-written model's constants of the same values
// (tests/support/qtw_reference.hpp), for the tests that hold one to the other.
#include "control/config.hpp"
#include "qtw_reference.hpp"

namespace tsmpc::test {
inline control::SystemConfig default_config() {
  return control::load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
}
inline const model::Model& qtw_model() {
  static const control::SystemConfig cfg = default_config();
  return *cfg.model;
}
inline qtw::VehicleParams vehicle_of(const model::Model& m) {
  qtw::VehicleParams v;
  v.Ixx = m.parameter("Ixx");
  v.Iyy = m.parameter("Iyy");
  v.Izz = m.parameter("Izz");
  v.k = m.parameter("k");
  v.l = m.parameter("l");
  v.lambda_tr = m.parameter("lambda_tr");
  return v;
}
}  // namespace tsmpc::test
