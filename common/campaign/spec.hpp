#pragma once
// A campaign file (YAML): a base scenario, the factors that vary, how they are sampled, the
// tunings compared on every sample, and the failure limits. Loading validates everything and
// every error names the file and the key (ConfigError).
//
//   name: inertia-gust                 optional label (default: the file's stem)
//   base: ../config/paper-step.yaml    the base system YAML (relative to the campaign file)
//   seed: 1                            campaign seed, >= 0 (default 1): samples and run seeds
//   sampling: lhs                      lhs (seeded Latin hypercube, default) | grid (full factorial)
//   samples: 200                       lhs: the number of samples, >= 1 (or --samples); grid: not allowed
//   factors:                           map, in file order; may be empty (then only the seeds vary)
//     plant.scale.Ixx: {range: [0.7, 1.3]}          continuous over [lo, hi] (lo <= hi)
//     plant.actuator.delay_steps: {values: [0, 1, 2]}   a list of levels
//     disturbances[0].sigma: {range: [0.5, 2.0], levels: 4}   grid: 4 evenly spaced levels (lhs
//                                                              ignores levels: it draws from the range)
//   tunings:                           non-empty list; names unique, [A-Za-z0-9_.-]+
//     - {name: analytical, method: analytical}      tuning/analytical.hpp on the base config;
//                                                    optional np0, nc0, lambda0, np_max,
//                                                    rho_tolerance, lambda_factor
//     - {name: pso, method: pso, seed: 1}           tuning/pso.hpp on the base config; optional
//                                                    population, iterations, log10_min, log10_max,
//                                                    nc, np, energy_weight, threads
//     - {name: manual, lambda: 1.0}                 uniform lambda (a number, or one per input of the model),
//                                                    Table I horizons; optional nc (5), np (29)
//     - {name: tuned, file: tuned.yaml}             a tuning file (relative to the campaign file)
//   failure:                           optional
//     divergence_rad: 1.5707963267948966   |y - y_des| beyond it on a true output = diverged (in the
//                                          outputs' units, rad for the quad-tilt-wing)
//     saturation_samples: 10               a command on a bound longer than this = saturated
//     saturation_tolerance: 1.0e-6         "on a bound": within this fraction of u_max - u_min
//   metrics:                           optional
//     settle_window_s: 5.0                 max_abs_error counts from the last reference change + this
//
// Factors (the YAML path of what they set in the base configuration's plant):
//   plant.scale.P                             the scale of the model's parameter P itself (1 = nominal)
//   plant.parameters.P                        the value of the model's parameter P in the plant
//   plant.actuator.delay_steps                integer: values must be integers; a range [lo, hi]
//                                             draws each integer lo..hi with equal probability
//   plant.actuator.lag_s                      s
//   disturbances[i].t                         step or sine start time, s
//   disturbances[i].torque | .amplitude | .sigma   (step | sine | gust) a MULTIPLIER of the base
//                                             entry's vector
//   disturbances[i].torque[j] | .amplitude[j] | .sigma[j]   component j (0..nu-1) itself, in input j's unit
//   disturbances[i].frequency_hz | .phase     sine
//   disturbances[i].tau_s                     gust
//   sensors.noise_sigma | sensors.bias        a MULTIPLIER of the base vector
//   sensors.noise_sigma[j] | sensors.bias[j]  component j (0..nx-1) itself
// i indexes the base scenario's `disturbances:` list; the field must belong to that entry's kind.
// So a vector named without an index scales the base's vector, everything else is set.
// The base scenario may use any model (model/limits.hpp): the database is sized by it.
// The resulting plant is validated (control::validate), and a factor whose range can produce a
// value the plant refuses (a scale <= 0, a negative sigma, ...) is refused at load time.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "control/config.hpp"
#include "tuning/analytical.hpp"
#include "tuning/pso.hpp"

namespace tsmpc::campaign {

enum class Sampling { Lhs, Grid };
const char* to_string(Sampling s);  ///< "lhs" | "grid"

/// What a factor sets (resolved from its name once, at load time).
struct FactorTarget {
  enum class Field {
    Scale, Parameter,
    DelaySteps, LagS,
    DistT, DistTorque, DistAmplitude, DistSigma, DistFrequency, DistPhase, DistTau,
    NoiseSigma, Bias,
  };
  Field field = Field::Scale;
  std::string parameter;  ///< the model's parameter of Scale and Parameter
  int index = -1;      ///< disturbances[index] for the Dist* fields
  int component = -1;  ///< [j] of a vector field; -1 = the whole vector (a multiplier)
  bool integer = false;  ///< delay_steps
};

struct Factor {
  std::string name;            ///< as written, e.g. "disturbances[0].sigma"
  FactorTarget target;
  std::vector<double> values;  ///< a list of levels (`values:`), else empty
  double lo = 0.0, hi = 0.0;   ///< `range:` (when values is empty)
  int levels = 0;              ///< grid levels of a range (`levels:`), 0 = not given
};

/// How a tuning is obtained (resolved once per campaign and stored in the database).
struct TuningSpec {
  enum class Method { Analytical, Pso, Manual, File };
  std::string name;
  Method method = Method::Manual;
  tuning::AnalyticalSettings analytical;  ///< Method::Analytical
  tuning::PsoSettings pso;                ///< Method::Pso
  Eigen::VectorXd lambda;                 ///< Method::Manual, one per input of the base's model
  int nc = 5, np = 29;                    ///< Method::Manual
  std::filesystem::path file;             ///< Method::File (resolved against the campaign dir)
};
const char* to_string(TuningSpec::Method m);  ///< "analytical" | "pso" | "manual" | "file"

struct FailureLimits {
  double divergence_rad = 1.5707963267948966;  ///< on |y_true - y_des|, any output, any sample (its unit)
  int saturation_samples = 10;                 ///< longest run on a bound must not exceed it
  double saturation_tolerance = 1e-6;          ///< relative to u_max - u_min
};

struct CampaignSpec {
  std::string name;
  std::filesystem::path file;        ///< the campaign file as given
  std::string text;                  ///< its text
  std::string hash;                  ///< SHA-256 hex of text
  std::filesystem::path base_file;   ///< the base system YAML (resolved)
  control::SystemConfig base;        ///< loaded from it
  std::uint64_t seed = 1;
  Sampling sampling = Sampling::Lhs;
  std::int64_t samples = 0;          ///< lhs: from the file (0 = not given); grid: the grid's size
  std::vector<Factor> factors;
  std::vector<TuningSpec> tunings;
  FailureLimits failure;
  double settle_window_s = 5.0;      ///< metrics.settle_window_s
};

/// Throws control::ConfigError naming the file and key.
CampaignSpec load_campaign(const std::filesystem::path& file);
/// base_dir: where `base:` and tuning files are resolved from.
CampaignSpec parse_campaign(const std::string& text, const std::string& source, const std::filesystem::path& base_dir);

/// SHA-256 of a text as 64 lowercase hex digits.
std::string sha256_hex(const std::string& text);

/// Applies one sample's factor values (factor order) and the run's seed to a plant: gust i of
/// the list is reseeded with stream_seed(run_seed, i), the sensors with stream_seed(run_seed,
/// kSensorStream). Throws std::invalid_argument naming the factor when the result is not a
/// valid plant.
control::PlantSpec apply_factors(const control::PlantSpec& base, const std::vector<Factor>& factors,
                                 const std::vector<double>& values, std::uint64_t run_seed);

inline constexpr std::uint64_t kSensorStream = 0xFFFFFFFFull;
/// splitmix64 (Steele, Lea, Flood 2014): the mixing function behind every derived seed.
std::uint64_t splitmix64(std::uint64_t x);
/// The seed of sample s: splitmix64(splitmix64(campaign_seed) + s) >> 1 (63 bits: a non-negative
/// SQLite integer). The same for every tuning, so tunings are compared on the same gusts and
/// sensor noise.
std::uint64_t run_seed(std::uint64_t campaign_seed, std::int64_t sample);
/// A generator's seed derived from the run's: splitmix64(run_seed ^ splitmix64(stream + 1)).
std::uint64_t stream_seed(std::uint64_t run_seed, std::uint64_t stream);

}  // namespace tsmpc::campaign
