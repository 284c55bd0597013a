#include "campaign/spec.hpp"

#include "control/yaml_reader.hpp"

#include <openssl/evp.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

namespace tsmpc::campaign {

using control::ConfigError;

const char* to_string(Sampling s) { return s == Sampling::Lhs ? "lhs" : "grid"; }

const char* to_string(TuningSpec::Method m) {
  switch (m) {
    case TuningSpec::Method::Analytical: return "analytical";
    case TuningSpec::Method::Pso: return "pso";
    case TuningSpec::Method::Manual: return "manual";
    case TuningSpec::Method::File: return "file";
  }
  return "?";
}

std::string sha256_hex(const std::string& text) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(text.data(), text.size(), md, &len, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("sha256: EVP_Digest failed");
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += hex[md[i] >> 4];
    out += hex[md[i] & 15];
  }
  return out;
}

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::uint64_t run_seed(std::uint64_t campaign_seed, std::int64_t sample) {
  return splitmix64(splitmix64(campaign_seed) + static_cast<std::uint64_t>(sample)) >> 1;
}

std::uint64_t stream_seed(std::uint64_t run_seed, std::uint64_t stream) {
  return splitmix64(run_seed ^ splitmix64(stream + 1));
}

namespace {

using Field = FactorTarget::Field;

using Reader = control::YamlReader;

// --- factor names ------------------------------------------------------------------------------

struct VectorInfo {
  Field field;
  control::DisturbanceKind kind;
  int size;
};

// Component `text` of a vector of n entries.
int component_in(const Reader& r, const std::string& key, const std::string& text, int n, const char* what) {
  const int c = std::stoi(text);
  if (c >= n)
    r.fail(key, "component [" + text + "] out of range: " + what + " " + std::to_string(n) + " (0.." +
                    std::to_string(n - 1) + ")");
  return c;
}

FactorTarget resolve_target(const Reader& r, const std::string& key, const std::string& name,
                            const control::SystemConfig& cfg) {
  const control::PlantSpec& base = cfg.plant;
  FactorTarget t;
  std::smatch m;
  static const std::regex parameter_re(R"(plant\.(scale|parameters)\.([A-Za-z_][A-Za-z0-9_]*))");
  if (std::regex_match(name, m, parameter_re)) {
    t.field = m[1] == "scale" ? Field::Scale : Field::Parameter;
    t.parameter = m[2];
    std::string names;
    for (const auto& p : cfg.model->parameters()) {
      if (p.name == t.parameter) return t;
      names += (names.empty() ? "" : ", ") + p.name;
    }
    r.fail(key, "unknown factor: model '" + cfg.model->name() + "' has no parameter " + t.parameter + " (" + names + ")");
  }
  static const std::pair<const char*, Field> scalars[] = {
      {"plant.actuator.delay_steps", Field::DelaySteps}, {"plant.actuator.lag_s", Field::LagS},
  };
  for (const auto& [n, f] : scalars)
    if (name == n) {
      t.field = f;
      t.integer = f == Field::DelaySteps;
      return t;
    }
  static const std::regex sensor_re(R"(sensors\.(noise_sigma|bias)(?:\[(\d+)\])?)");
  if (std::regex_match(name, m, sensor_re)) {
    t.field = m[1] == "noise_sigma" ? Field::NoiseSigma : Field::Bias;
    if (m[2].matched) {
      t.component = component_in(r, key, m[2], cfg.model->nx(), "the sensors have");
    }
    return t;
  }
  static const std::regex dist_re(R"(disturbances\[(\d+)\]\.([a-z_]+)(?:\[(\d+)\])?)");
  if (!std::regex_match(name, m, dist_re))
    r.fail(key, "unknown factor (plant.scale.P, plant.parameters.P for a parameter P of the model, "
                "plant.actuator.delay_steps|lag_s, "
                "disturbances[i].t|torque|amplitude|frequency_hz|phase|sigma|tau_s, sensors.noise_sigma|bias, "
                "a vector field optionally with [j])");
  const std::size_t i = std::stoul(m[1]);
  if (i >= base.disturbances.size())
    r.fail(key, "the base scenario has " + std::to_string(base.disturbances.size()) + " disturbances, no [" +
                    m[1].str() + "]");
  t.index = static_cast<int>(i);
  const auto kind = base.disturbances[i].kind;
  const std::string field = m[2];
  struct Entry {
    const char* name;
    Field field;
    std::vector<control::DisturbanceKind> kinds;
    bool vector;
  };
  using K = control::DisturbanceKind;
  static const Entry entries[] = {
      {"t", Field::DistT, {K::Step, K::Sine}, false},        {"torque", Field::DistTorque, {K::Step}, true},
      {"amplitude", Field::DistAmplitude, {K::Sine}, true},  {"frequency_hz", Field::DistFrequency, {K::Sine}, false},
      {"phase", Field::DistPhase, {K::Sine}, false},         {"sigma", Field::DistSigma, {K::Gust}, true},
      {"tau_s", Field::DistTau, {K::Gust}, false},
  };
  for (const auto& e : entries) {
    if (field != e.name) continue;
    bool ok = false;
    for (auto k : e.kinds) ok = ok || k == kind;
    if (!ok)
      r.fail(key, "disturbances[" + m[1].str() + "] of the base scenario is a " + control::to_string(kind) +
                      ", which has no '" + field + "'");
    t.field = e.field;
    if (m[3].matched) {
      if (!e.vector) r.fail(key, "'" + field + "' is a number, it has no components");
      t.component = component_in(r, key, m[3], cfg.model->nu(), "the model's inputs are");
    }
    return t;
  }
  r.fail(key, "unknown disturbance field '" + field + "' (t, torque, amplitude, frequency_hz, phase, sigma, tau_s)");
}

template <typename V>
void set_vector(V& v, int component, double value) {
  if (component >= v.size())
    throw std::invalid_argument("component [" + std::to_string(component) + "] of a vector of " + std::to_string(v.size()));
  if (component < 0)
    v *= value;
  else
    v[component] = value;
}

}  // namespace

control::PlantSpec apply_factors(const control::PlantSpec& base, const std::vector<Factor>& factors,
                                 const std::vector<double>& values, std::uint64_t seed) {
  if (values.size() != factors.size())
    throw std::invalid_argument("apply_factors: " + std::to_string(values.size()) + " values for " +
                                std::to_string(factors.size()) + " factors");
  control::PlantSpec p = base;
  for (std::size_t f = 0; f < factors.size(); ++f) {
    const FactorTarget& t = factors[f].target;
    const double v = values[f];
    if (!std::isfinite(v)) throw std::invalid_argument(factors[f].name + ": value is not finite");
    control::Disturbance* d = t.index >= 0 ? &p.disturbances.at(t.index) : nullptr;
    switch (t.field) {
      case Field::Scale: p.scale[t.parameter] = v; break;
      case Field::Parameter: p.parameters[t.parameter] = v; break;
      case Field::DelaySteps:
        if (v != std::round(v)) throw std::invalid_argument(factors[f].name + ": must be an integer, got " + std::to_string(v));
        p.actuator.delay_steps = static_cast<int>(v);
        break;
      case Field::LagS: p.actuator.lag_s = v; break;
      case Field::DistT: d->t = v; break;
      case Field::DistTorque: set_vector(d->torque, t.component, v); break;
      case Field::DistAmplitude: set_vector(d->amplitude, t.component, v); break;
      case Field::DistSigma: set_vector(d->sigma, t.component, v); break;
      case Field::DistFrequency: d->frequency_hz = v; break;
      case Field::DistPhase: d->phase = v; break;
      case Field::DistTau: d->tau_s = v; break;
      case Field::NoiseSigma: set_vector(p.sensors.noise_sigma, t.component, v); break;
      case Field::Bias: set_vector(p.sensors.bias, t.component, v); break;
    }
  }
  for (std::size_t i = 0; i < p.disturbances.size(); ++i)
    if (p.disturbances[i].kind == control::DisturbanceKind::Gust) p.disturbances[i].seed = stream_seed(seed, i);
  p.sensors.seed = stream_seed(seed, kSensorStream);
  control::validate(p);
  return p;
}

namespace {

Factor parse_factor(const Reader& r, const std::string& name, const YAML::Node& n, const control::SystemConfig& base,
                    Sampling sampling) {
  const std::string key = "factors." + name;
  Factor f;
  f.name = name;
  f.target = resolve_target(r, key, name, base);
  r.only_keys(n, key, {"range", "values", "levels"});
  const YAML::Node range = n["range"], values = n["values"], levels = n["levels"];
  if (!!range == !!values) r.fail(key, "needs exactly one of range: [lo, hi] or values: [...]");
  if (values) {
    if (!values.IsSequence() || values.size() == 0) r.fail(key + ".values", "must be a non-empty list of numbers");
    for (std::size_t i = 0; i < values.size(); ++i) {
      const std::string k = key + ".values[" + std::to_string(i) + "]";
      const double v = r.number(values[i], k);
      if (f.target.integer && v != std::round(v)) r.fail(k, "must be an integer");
      f.values.push_back(v);
    }
    if (levels) r.fail(key + ".levels", "only with range:");
  } else {
    if (!range.IsSequence() || range.size() != 2) r.fail(key + ".range", "must be [lo, hi]");
    f.lo = r.number(range[0], key + ".range[0]");
    f.hi = r.number(range[1], key + ".range[1]");
    if (f.lo > f.hi)
      r.fail(key + ".range", "lo > hi (" + std::to_string(f.lo) + " > " + std::to_string(f.hi) + ")");
    if (f.target.integer && (f.lo != std::round(f.lo) || f.hi != std::round(f.hi)))
      r.fail(key + ".range", "must have integer ends");
    if (levels) {
      const long l = r.integer(levels, key + ".levels");
      if (l < 1) r.fail(key + ".levels", "must be >= 1");
      if (l == 1 && f.lo != f.hi) r.fail(key + ".levels", "1 level needs lo == hi");
      if (f.target.integer && l > 1 && std::fmod((f.hi - f.lo), double(l - 1)) != 0)
        r.fail(key + ".levels", "the levels of an integer factor must be integers (hi - lo divisible by levels - 1)");
      f.levels = static_cast<int>(l);
    } else if (sampling == Sampling::Grid) {
      r.fail(key + ".levels", "missing: a range needs levels: n for sampling: grid");
    }
  }
  // The plant accepts every value of the factor if it accepts the extremes (each check is a
  // convex set of the value).
  std::vector<double> probe = f.values;
  if (probe.empty()) probe = {f.lo, f.hi};
  for (double v : probe) {
    try {
      apply_factors(base.plant, {f}, {v}, 0);
    } catch (const std::invalid_argument& e) {
      r.fail(key, "value " + std::to_string(v) + " gives an invalid plant: " + e.what());
    }
  }
  return f;
}

// A manual tuning: lambda (a number, or one per input of the model's nu), nc and np.
void parse_manual(const Reader& r, const YAML::Node& n, const std::string& k, int nu, TuningSpec& t) {
  r.only_keys(n, k, {"name", "lambda", "nc", "np", "method"});
  if (n["method"] && r.text(n["method"], k + ".method") != "manual") r.fail(k + ".method", "lambda: goes with method: manual");
  t.method = TuningSpec::Method::Manual;
  const YAML::Node l = n["lambda"];
  t.lambda.resize(nu);
  if (l.IsSequence()) {
    if (l.size() != static_cast<std::size_t>(nu))
      r.fail(k + ".lambda", "must be a number or " + std::to_string(nu) + " numbers (one per input of the model), got " +
                                std::to_string(l.size()));
    for (int i = 0; i < nu; ++i) t.lambda[i] = r.number(l[i], k + ".lambda[" + std::to_string(i) + "]");
  } else {
    t.lambda.setConstant(r.number(l, k + ".lambda"));
  }
  if ((t.lambda.array() <= 0).any()) r.fail(k + ".lambda", "must be > 0");
  t.nc = static_cast<int>(r.integer(n, k, "nc", 5));
  t.np = static_cast<int>(r.integer(n, k, "np", 29));
  if (t.nc < 1 || t.np <= t.nc) r.fail(k, "needs 1 <= nc < np");
}

TuningSpec parse_tuning_spec(const Reader& r, const YAML::Node& n, const std::string& key,
                             const std::filesystem::path& dir, int nu) {
  if (!n.IsMap()) r.fail(key, "must be a map");
  TuningSpec t;
  const YAML::Node name = n["name"];
  if (!name) r.fail(key + ".name", "missing required key");
  t.name = r.text(name, key + ".name");
  static const std::regex ok(R"([A-Za-z0-9_.-]+)");
  if (!std::regex_match(t.name, ok)) r.fail(key + ".name", "must match [A-Za-z0-9_.-]+, got '" + t.name + "'");
  const std::string k = key + " (" + t.name + ")";
  if (n["file"]) {
    r.only_keys(n, k, {"name", "file"});
    t.method = TuningSpec::Method::File;
    t.file = r.text(n["file"], k + ".file");
    if (t.file.is_relative()) t.file = dir / t.file;
    return t;
  }
  if (n["lambda"]) {
    parse_manual(r, n, k, nu, t);
    return t;
  }
  if (!n["method"]) r.fail(k, "needs method: analytical|pso, lambda: or file:");
  const std::string m = r.text(n["method"], k + ".method");
  if (m == "analytical") {
    r.only_keys(n, k, {"name", "method", "np0", "nc0", "lambda0", "np_max", "rho_tolerance", "lambda_factor"});
    t.method = TuningSpec::Method::Analytical;
    auto& s = t.analytical;
    s.np0 = static_cast<int>(r.integer(n, k, "np0", s.np0));
    s.nc0 = static_cast<int>(r.integer(n, k, "nc0", s.nc0));
    s.lambda0 = r.number(n, k, "lambda0", s.lambda0);
    s.np_max = static_cast<int>(r.integer(n, k, "np_max", s.np_max));
    s.rho_tolerance = r.number(n, k, "rho_tolerance", s.rho_tolerance);
    s.lambda_factor = r.number(n, k, "lambda_factor", s.lambda_factor);
    try {
      tuning::validate(s);
    } catch (const std::exception& e) {
      r.fail(k, e.what());
    }
  } else if (m == "pso") {
    r.only_keys(n, k, {"name", "method", "seed", "population", "iterations", "log10_min", "log10_max", "nc", "np",
                       "energy_weight", "threads"});
    t.method = TuningSpec::Method::Pso;
    auto& s = t.pso;
    const long seed = r.integer(n, k, "seed", static_cast<long>(s.seed));
    if (seed < 0) r.fail(k + ".seed", "must be >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
    s.population = static_cast<int>(r.integer(n, k, "population", s.population));
    s.iterations = static_cast<int>(r.integer(n, k, "iterations", s.iterations));
    s.log10_min = r.number(n, k, "log10_min", s.log10_min);
    s.log10_max = r.number(n, k, "log10_max", s.log10_max);
    s.nc = static_cast<int>(r.integer(n, k, "nc", s.nc));
    s.np = static_cast<int>(r.integer(n, k, "np", s.np));
    s.cost.energy_weight = r.number(n, k, "energy_weight", s.cost.energy_weight);
    s.threads = static_cast<int>(r.integer(n, k, "threads", s.threads));
    try {
      tuning::validate(s);
    } catch (const std::exception& e) {
      r.fail(k, e.what());
    }
  } else {
    r.fail(k + ".method", "unknown method '" + m + "' (analytical, pso; or lambda: / file:)");
  }
  return t;
}

// seed, sampling and samples.
void parse_sampling(const Reader& r, const YAML::Node& root, CampaignSpec& c) {
  if (root["seed"]) {
    const long s = r.integer(root["seed"], "seed");
    if (s < 0) r.fail("seed", "must be >= 0");
    c.seed = static_cast<std::uint64_t>(s);
  }
  if (root["sampling"]) {
    const std::string s = r.text(root["sampling"], "sampling");
    if (s == "lhs") c.sampling = Sampling::Lhs;
    else if (s == "grid") c.sampling = Sampling::Grid;
    else r.fail("sampling", "must be lhs or grid, got '" + s + "'");
  }
  if (root["samples"]) {
    if (c.sampling == Sampling::Grid) r.fail("samples", "not used with sampling: grid (the grid's size is the product of the levels)");
    const long n = r.integer(root["samples"], "samples");
    if (n < 1) r.fail("samples", "must be >= 1, got " + std::to_string(n));
    c.samples = n;
  }
}

// factors; a grid's sample count is the product of the levels.
void parse_factors(const Reader& r, const YAML::Node& root, CampaignSpec& c) {
  if (const YAML::Node fs = root["factors"]) {
    if (!fs.IsMap()) r.fail("factors", "must be a map of factor name -> {range|values}");
    std::set<std::string> seen;
    for (const auto& kv : fs) {
      const std::string name = kv.first.as<std::string>();
      if (!seen.insert(name).second) r.fail("factors." + name, "appears twice");
      c.factors.push_back(parse_factor(r, name, kv.second, c.base, c.sampling));
    }
  }
  if (c.sampling == Sampling::Grid) {
    std::int64_t n = 1;
    for (const auto& f : c.factors) {
      n *= f.values.empty() ? f.levels : static_cast<std::int64_t>(f.values.size());
      if (n > 100000000) r.fail("factors", "the grid has more than 1e8 points");
    }
    c.samples = n;
  }
}

void parse_tunings(const Reader& r, const YAML::Node& root, const std::filesystem::path& dir, CampaignSpec& c) {
  const YAML::Node ts = root["tunings"];
  if (!ts) r.fail("tunings", "missing required key (the tunings to compare)");
  if (!ts.IsSequence() || ts.size() == 0) r.fail("tunings", "must be a non-empty list");
  std::set<std::string> names;
  for (std::size_t i = 0; i < ts.size(); ++i) {
    TuningSpec t = parse_tuning_spec(r, ts[i], "tunings[" + std::to_string(i) + "]", dir, c.base.model->nu());
    if (!names.insert(t.name).second) r.fail("tunings[" + std::to_string(i) + "].name", "'" + t.name + "' appears twice");
    c.tunings.push_back(std::move(t));
  }
}

// failure and metrics.
void parse_limits(const Reader& r, const YAML::Node& root, CampaignSpec& c) {
  if (const YAML::Node f = root["failure"]) {
    r.only_keys(f, "failure", {"divergence_rad", "saturation_samples", "saturation_tolerance"});
    c.failure.divergence_rad = r.number(f, "failure", "divergence_rad", c.failure.divergence_rad);
    if (!(c.failure.divergence_rad > 0)) r.fail("failure.divergence_rad", "must be > 0");
    const long s = r.integer(f, "failure", "saturation_samples", c.failure.saturation_samples);
    if (s < 0) r.fail("failure.saturation_samples", "must be >= 0");
    c.failure.saturation_samples = static_cast<int>(s);
    c.failure.saturation_tolerance = r.number(f, "failure", "saturation_tolerance", c.failure.saturation_tolerance);
    if (!(c.failure.saturation_tolerance >= 0) || c.failure.saturation_tolerance >= 0.5)
      r.fail("failure.saturation_tolerance", "must be in [0, 0.5)");
  }
  if (const YAML::Node m = root["metrics"]) {
    r.only_keys(m, "metrics", {"settle_window_s"});
    c.settle_window_s = r.number(m, "metrics", "settle_window_s", c.settle_window_s);
    if (c.settle_window_s < 0) r.fail("metrics.settle_window_s", "must be >= 0");
  }
}

}  // namespace

CampaignSpec parse_campaign(const std::string& text, const std::string& source, const std::filesystem::path& dir) {
  const Reader r{source, true};  // a campaign's numbers are finite
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": malformed YAML: " + e.what());
  }
  if (!root.IsMap()) r.fail("(top level)", "must be a map");
  r.only_keys(root, "", {"name", "base", "seed", "sampling", "samples", "factors", "tunings", "failure", "metrics"});
  CampaignSpec c;
  c.file = source;
  c.text = text;
  c.hash = sha256_hex(text);
  c.name = root["name"] ? r.text(root["name"], "name") : std::filesystem::path(source).stem().string();

  if (!root["base"]) r.fail("base", "missing required key (the base system YAML)");
  c.base_file = r.text(root["base"], "base");
  if (c.base_file.is_relative()) c.base_file = dir / c.base_file;
  try {
    c.base = control::load_system_config(c.base_file.string());
  } catch (const ConfigError& e) {
    r.fail("base", e.what());
  }
  parse_sampling(r, root, c);
  parse_factors(r, root, c);
  parse_tunings(r, root, dir, c);
  parse_limits(r, root, c);
  return c;
}

CampaignSpec load_campaign(const std::filesystem::path& file) {
  std::ifstream f(file);
  if (!f) throw ConfigError(file.string() + ": cannot open campaign file");
  std::stringstream ss;
  ss << f.rdbuf();
  const auto dir = file.parent_path();
  return parse_campaign(ss.str(), file.string(), dir.empty() ? "." : dir);
}

}  // namespace tsmpc::campaign
