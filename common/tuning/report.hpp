#pragma once
// What the tuners write next to the tuning (the `inputs` and `diagnostics` maps of the tuning
// file) and the readable derivation printed by `tsmpc-tune analytical --explain`.
#include <yaml-cpp/yaml.h>

#include <string>

#include "tuning/analytical.hpp"
#include "tuning/certify.hpp"
#include "tuning/pso.hpp"

namespace tsmpc::tuning {

/// The `inputs` map: what a tuning is derived for (the configuration's Ts, the model's name,
/// SHA-256 and parameters); control::foreign_tuning compares it with the configuration of use.
YAML::Node config_inputs(const control::SystemConfig& cfg);
/// {inputs: ..., diagnostics: ...} for write_tuning_file's `extra`.
YAML::Node analytical_extra(const control::SystemConfig& cfg, const AnalyticalResult& r);
YAML::Node pso_extra(const control::SystemConfig& cfg, const PsoResult& r);

/// The certificate of the blended loop (tuning/certify.hpp) for diagnostics.certificate.
YAML::Node certificate_yaml(const CertifyResult& c);

/// One table per step (III-A, III-B, III-C) per region, plain text.
std::string explain(const AnalyticalResult& r);

}  // namespace tsmpc::tuning
