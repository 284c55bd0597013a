#pragma once
// The system configuration (YAML) shared by tsmpc-sim, the tuners and every service: the model
// (`model:`, a model file, docs/models.md; `vehicle:` and `premises:` replace its parameters and
// sectors), scenario, constraints, MPC and solver settings, and the tunings of the local
// controllers, one per vertex of the model's T-S model; every vector is sized by the model; `plant:`, `disturbances:` and `sensors:` say what the plant simulates beyond the
// model (control/plant_spec.hpp). Loading validates everything and names the offending key.
#include <yaml-cpp/yaml.h>

#include <memory>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "model/model.hpp"

#include "control/mpc.hpp"
#include "control/plant.hpp"
#include "control/plant_spec.hpp"
#include "control/ts_model.hpp"

namespace tsmpc::control {

/// Bad configuration: the message names the file and the key.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// y_des from time t on (piecewise constant).
struct ReferenceStep {
  double t = 0.0;
  OutputVec y_des;  ///< one value per output
};

struct Scenario {
  std::string name = "paper-step";    ///< shown in recordings
  double Ts = 0.1;                    ///< sample time, s
  int steps = 100;                    ///< samples to run
  StateVec x0;                        ///< initial state (zero when the file says none)
  InputVec u_prev0;                   ///< u(-1) (zero when the file says none)
  std::vector<ReferenceStep> references;  ///< in time order, at least one
  /// y_des(k): the last reference whose time is <= k Ts (with a tolerance of Ts/1000); zero before
  /// the first.
  OutputVec reference_at(int k) const;
};

/// The local controllers' tunings, one per vertex, in region order (regions[j].region == j + 1).
struct TuningSet {
  std::string method = "manual";  ///< manual, analytical, pso, ...
  std::vector<RegionTuning> regions;
};

/// The built-in model, `model: qtw` (and what a system file without `model:` flies):
/// deploy/models/qtw.yaml, embedded at build time.
std::string_view builtin_model_text();
inline constexpr const char* kBuiltinModel = "qtw";
inline constexpr const char* kBuiltinModelSource = "built-in model qtw (deploy/models/qtw.yaml)";

struct SystemConfig {
  /// The plant as the controllers know it: sizes, f, premises, C and the vertex models. Shared by
  /// copies (const; evaluate it through a model::Evaluator of your own in a loop or a thread).
  std::shared_ptr<const model::Model> model;
  Scenario scenario;
  MpcBounds bounds;
  SoftConstraintWeights soft;
  double output_weight = 1.0;
  qp::QpSettings qp;
  IntegratorSettings integrator;
  PlantSpec plant;          ///< what the plant simulates beyond the model (nominal when absent)
  TuningSet tuning;
  std::string source;       ///< file the configuration came from
  std::string source_text;  ///< its text, recorded with every run
};

/// Loads and validates; throws ConfigError naming the file and key.
SystemConfig load_system_config(const std::string& path);
/// `recorded_model`: the model file's text as a run recorded it, read instead of what `model:`
/// names (which may have changed or gone since).
SystemConfig parse_system_config(const std::string& yaml_text, const std::string& source,
                                 const std::string& base_dir = ".",
                                 const std::optional<std::string>& recorded_model = std::nullopt);

/// A tuning file as written by tsmpc-tune: `method`, `regions: [{region, nc, np, lambda}]`,
/// optional `inputs` and `diagnostics` maps (kept opaque here); checked against model m: one
/// region per vertex, each lambda n_in * Nc values (or n_in, repeated over Nc). Throws ConfigError
/// naming the file, the key and both sizes.
TuningSet load_tuning_file(const std::string& path, const model::Model& m);
TuningSet parse_tuning(const YAML::Node& node, const std::string& where, const model::Model& m);

/// What a tuning file says it was derived for (its `inputs` as tsmpc-tune writes them: Ts, the
/// model's name and SHA-256, its parameters under `vehicle`) against the configuration it is used
/// with: nullopt when they agree or the file says nothing (written by hand), else the first field
/// that differs, with both values ("inputs.Ts: derived for 0.05, the configuration has 0.1").
std::optional<std::string> foreign_tuning(const YAML::Node& file, const SystemConfig& cfg);
/// load_tuning_file for use with cfg: a tuning derived for another configuration throws
/// ConfigError naming the file, the field and both values, unless allow_foreign.
TuningSet load_tuning_file(const std::string& path, const SystemConfig& cfg, bool allow_foreign = false);

/// Writes a tuning file atomically (temporary file + rename: never a half file). `extra` is
/// merged at the top level (inputs, diagnostics, wall time).
void write_tuning_file(const std::string& path, const TuningSet& tuning, const YAML::Node& extra = {});
YAML::Node tuning_to_yaml(const TuningSet& tuning);

/// The text of a system file written elsewhere than `base_dir`, its own folder: a top-level
/// `model:` naming a model file by a relative path is named absolutely (a built-in model's name
/// and everything else, comments included, are kept).
std::string with_model_named_absolutely(const std::string& system_text, const std::filesystem::path& base_dir);

/// Vertex `region` (1..V) of the model's T-S model, and its premises.
LinearModel vertex_model(const SystemConfig& cfg, int region);
Eigen::VectorXd vertex_premises(const SystemConfig& cfg, int region);

/// The local QP of `tuning.region` for this configuration: ZOH of the vertex model at Ts.
LocalMpcProblem make_local_problem(const SystemConfig& cfg, const RegionTuning& tuning);

}  // namespace tsmpc::control
