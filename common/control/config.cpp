#include "control/config.hpp"

#include "control/yaml_reader.hpp"

#include <charconv>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <set>
#include <sstream>

#include "model/model_file.hpp"
#include "proc/files.hpp"

namespace tsmpc::control {

namespace detail {
std::string_view builtin_model_text();  // builtin_model.cpp, generated from deploy/models/qtw.yaml
}

std::string_view builtin_model_text() { return detail::builtin_model_text(); }

namespace {

using Reader = YamlReader;

RegionTuning parse_region(const Reader& r, const YAML::Node& n, const std::string& key, const model::Model& m) {
  r.only_keys(n, key, {"region", "nc", "np", "lambda", "controller_id", "diagnostics"});
  RegionTuning t;
  t.region = static_cast<int>(r.integer(n, key, "region", true, 0));
  t.nc = static_cast<int>(r.integer(n, key, "nc", true, 0));
  t.np = static_cast<int>(r.integer(n, key, "np", true, 0));
  const std::string lk = key + ".lambda";
  const YAML::Node l = r.child(n, key, "lambda", true);
  const Eigen::VectorXd v = r.vector(l, lk);
  const int nu = m.nu();
  if (v.size() == nu * t.nc) {
    t.lambda = v;
  } else if (v.size() == nu) {  // one value per input, repeated over the control horizon
    t.lambda = v.replicate(t.nc, 1);
  } else {
    r.fail(lk, "must have n_in*Nc = " + std::to_string(nu * t.nc) + " (or n_in = " + std::to_string(nu) +
                   ") values for model '" + m.name() + "', got " + std::to_string(v.size()));
  }
  try {
    validate(t, nu, m.nv());
  } catch (const std::invalid_argument& e) {
    r.fail(key, e.what());
  }
  return t;
}

TuningSet parse_tuning_with(const Reader& r, const YAML::Node& n, const std::string& key, const model::Model& m) {
  if (!n.IsMap()) r.fail(key.empty() ? "(top level)" : key, "must be a map");
  TuningSet ts;
  ts.method = r.text(n, key, "method", false, "manual");
  const YAML::Node regs = r.child(n, key, "regions", true);
  const std::string rk = Reader::join(key, "regions");
  const auto nv = static_cast<std::size_t>(m.nv());
  if (!regs.IsSequence() || regs.size() != nv)
    r.fail(rk, "must be a list of " + std::to_string(nv) + " regions (one per vertex of model '" + m.name() + "'), got " +
                   (regs.IsSequence() ? std::to_string(regs.size()) : std::string("no list")));
  ts.regions.resize(nv);
  std::vector<bool> seen(nv);
  for (std::size_t i = 0; i < regs.size(); ++i) {
    const RegionTuning t = parse_region(r, regs[i], rk + "[" + std::to_string(i) + "]", m);
    const auto j = static_cast<std::size_t>(t.region - 1);
    if (seen[j]) r.fail(rk, "region " + std::to_string(t.region) + " appears twice");
    seen[j] = true;
    ts.regions[j] = t;
  }
  return ts;
}

// A map of the model's parameters (`vehicle:`, `plant.parameters:`, `plant.vehicle:`,
// `plant.scale:`): each key one of the model's parameter names.
ParameterValues parse_parameters(const Reader& r, const YAML::Node& v, const std::string& key,
                                 const model::ModelDescription& m) {
  if (!v.IsMap()) r.fail(key, "must be a map of the model's parameters");
  ParameterValues out;
  for (const auto& kv : v) {
    const auto name = kv.first.as<std::string>();
    bool known = false;
    std::string names;
    for (const auto& p : m.parameters) {
      known = known || p.name == name;
      names += (names.empty() ? "" : ", ") + p.name;
    }
    if (!known) r.fail(key + "." + name, "unknown key: model '" + m.name + "' has no parameter " + name + " (" + names + ")");
    out[name] = r.number(kv.second, key + "." + name);
  }
  return out;
}

std::uint64_t parse_seed(const Reader& r, const YAML::Node& n, const std::string& key) {
  const YAML::Node c = n["seed"];
  if (!c) return 0;
  if (!c.IsScalar()) r.fail(key + ".seed", "must be an integer >= 0");
  try {
    return c.as<std::uint64_t>();
  } catch (const YAML::Exception&) {
    r.fail(key + ".seed", "must be an integer >= 0, got '" + c.Scalar() + "'");
  }
}

// `plant:`, `disturbances:` and `sensors:` (control/plant_spec.hpp); `nominal` is the model.
PlantSpec parse_plant_spec(const Reader& r, const YAML::Node& root, const model::Model& nominal) {
  PlantSpec s;
  s.sensors.noise_sigma = StateVec::Zero(nominal.nx());  // sized, so a campaign factor can set one entry
  s.sensors.bias = StateVec::Zero(nominal.nx());
  if (const auto p = root["plant"]) {
    r.only_keys(p, "plant", {"parameters", "vehicle", "scale", "actuator"});
    if (p["parameters"] && p["vehicle"]) r.fail("plant.vehicle", "say it in plant.parameters only");
    for (const char* k : {"parameters", "vehicle"})
      if (const auto v = p[k]) s.parameters = parse_parameters(r, v, std::string("plant.") + k, nominal.description());
    if (const auto sc = p["scale"]) s.scale = parse_parameters(r, sc, "plant.scale", nominal.description());
    if (const auto a = p["actuator"]) {
      r.only_keys(a, "plant.actuator", {"delay_steps", "lag_s"});
      const long d = r.integer(a, "plant.actuator", "delay_steps", false, 0);
      if (d < 0 || d > kMaxDelaySteps)
        r.fail("plant.actuator.delay_steps", "must be in 0.." + std::to_string(kMaxDelaySteps) + ", got " + std::to_string(d));
      s.actuator.delay_steps = static_cast<int>(d);
      s.actuator.lag_s = r.number(a, "plant.actuator", "lag_s", false, 0.0);
    }
  }
  if (const auto ds = root["disturbances"]) {
    if (!ds.IsSequence()) r.fail("disturbances", "must be a list of {kind: step|sine|gust, ...}");
    for (std::size_t i = 0; i < ds.size(); ++i) {
      const std::string k = "disturbances[" + std::to_string(i) + "]";
      const YAML::Node n = ds[i];
      if (!n.IsMap()) r.fail(k, "must be a map with a kind");
      const std::string kind = r.text(n, k, "kind", true, "");
      Disturbance d;
      if (kind == "step") {
        r.only_keys(n, k, {"kind", "t", "torque"});
        d.kind = DisturbanceKind::Step;
        d.t = r.number(n, k, "t", true, 0.0);
        d.torque = r.sized(n, k, "torque", true, nominal.nu(), "input");
      } else if (kind == "sine") {
        r.only_keys(n, k, {"kind", "t", "amplitude", "frequency_hz", "phase"});
        d.kind = DisturbanceKind::Sine;
        d.t = r.number(n, k, "t", false, 0.0);
        d.amplitude = r.sized(n, k, "amplitude", true, nominal.nu(), "input");
        d.frequency_hz = r.number(n, k, "frequency_hz", true, 0.0);
        d.phase = r.number(n, k, "phase", false, 0.0);
      } else if (kind == "gust") {
        r.only_keys(n, k, {"kind", "sigma", "tau_s", "seed"});
        d.kind = DisturbanceKind::Gust;
        d.sigma = r.sized(n, k, "sigma", true, nominal.nu(), "input");
        d.tau_s = r.number(n, k, "tau_s", true, 0.0);
        d.seed = parse_seed(r, n, k);
      } else {
        r.fail(k + ".kind", "unknown disturbance kind '" + kind + "' (step, sine or gust)");
      }
      s.disturbances.push_back(d);
    }
  }
  if (const auto sn = root["sensors"]) {
    r.only_keys(sn, "sensors", {"noise_sigma", "bias", "seed"});
    s.sensors.noise_sigma = r.sized(sn, "sensors", "noise_sigma", false, nominal.nx(), "state", s.sensors.noise_sigma);
    s.sensors.bias = r.sized(sn, "sensors", "bias", false, nominal.nx(), "state", s.sensors.bias);
    s.sensors.seed = parse_seed(r, sn, "sensors");
  }
  try {
    validate(s, nominal);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(r.source + ": " + e.what());
  }
  return s;
}

}  // namespace

OutputVec Scenario::reference_at(int k) const {
  const double t = k * Ts + 1e-3 * Ts;
  OutputVec y = OutputVec::Zero(references.empty() ? 0 : references.front().y_des.size());
  for (const auto& r : references)
    if (r.t <= t) y = r.y_des;
  return y;
}

TuningSet parse_tuning(const YAML::Node& node, const std::string& where, const model::Model& m) {
  return parse_tuning_with(Reader{where}, node, "", m);
}

TuningSet load_tuning_file(const std::string& path, const model::Model& m) {
  YAML::Node n;
  try {
    n = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot open tuning file");
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ": malformed YAML: " + e.what());
  }
  const Reader r{path};
  if (!n.IsMap()) r.fail("(top level)", "must be a map");
  return parse_tuning_with(r, n, "", m);
}

namespace {
std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}
}  // namespace

std::optional<std::string> foreign_tuning(const YAML::Node& file, const SystemConfig& cfg) {
  const YAML::Node in = file.IsMap() ? file["inputs"] : YAML::Node();
  if (!in || !in.IsMap()) return std::nullopt;
  const model::Model& m = *cfg.model;
  const auto differs = [](const std::string& key, const std::string& theirs, const std::string& ours) {
    return "inputs." + key + ": derived for " + theirs + ", the configuration has " + ours;
  };
  try {
    if (in["Ts"] && in["Ts"].as<double>() != cfg.scenario.Ts)
      return differs("Ts", shortest(in["Ts"].as<double>()) + " s", shortest(cfg.scenario.Ts) + " s");
    if (in["model"] && in["model"].as<std::string>() != m.name())
      return differs("model", "'" + in["model"].as<std::string>() + "'", "'" + m.name() + "'");
    if (const YAML::Node p = in["vehicle"]; p && p.IsMap())
      for (const auto& par : m.parameters())
        if (p[par.name] && p[par.name].as<double>() != par.value)
          return differs("vehicle." + par.name, shortest(p[par.name].as<double>()), shortest(par.value));
    if (in["model_sha256"] && in["model_sha256"].as<std::string>() != m.sha256())
      return differs("model_sha256", in["model_sha256"].as<std::string>(), m.sha256() + " (another model file text)");
  } catch (const YAML::Exception& e) {
    return std::string("inputs: malformed: ") + e.what();
  }
  return std::nullopt;
}

std::string with_model_named_absolutely(const std::string& text, const std::filesystem::path& base_dir) {
  static const std::regex line(R"((^|\n)model:[ \t]*(["']?)([^"'#\n]*?)\2([ \t]*(#[^\n]*)?)(?=\n|$))");
  std::smatch m;
  if (!std::regex_search(text, m, line)) return text;
  const std::string named = m[3].str();
  if (named.find_first_of("/.") == std::string::npos || std::filesystem::path(named).is_absolute()) return text;
  const std::string abs = std::filesystem::absolute(base_dir / named).lexically_normal().string();
  return m.prefix().str() + m[1].str() + "model: " + abs + m[4].str() + m.suffix().str();
}

TuningSet load_tuning_file(const std::string& path, const SystemConfig& cfg, bool allow_foreign) {
  TuningSet t = load_tuning_file(path, *cfg.model);
  if (allow_foreign) return t;
  if (const auto why = foreign_tuning(YAML::LoadFile(path), cfg))
    throw ConfigError(path + ": " + *why + " (" + cfg.source + "); --allow-foreign-tuning uses it all the same");
  return t;
}

YAML::Node tuning_to_yaml(const TuningSet& t) {
  YAML::Node n;
  n["method"] = t.method;
  for (const auto& reg : t.regions) {
    YAML::Node r;
    r["region"] = reg.region;
    r["nc"] = reg.nc;
    r["np"] = reg.np;
    for (int i = 0; i < reg.lambda.size(); ++i) r["lambda"].push_back(reg.lambda[i]);
    r["lambda"].SetStyle(YAML::EmitterStyle::Flow);
    n["regions"].push_back(r);
  }
  return n;
}

void write_tuning_file(const std::string& path, const TuningSet& t, const YAML::Node& extra) {
  YAML::Node n = tuning_to_yaml(t);
  if (extra && extra.IsMap())
    for (const auto& kv : extra) n[kv.first.as<std::string>()] = kv.second;
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << n;
  tsmpc::proc::write_file_replacing(path, std::string("# tsmpc tuning file (written by tsmpc)\n") + out.c_str() + "\n");
}

namespace {

// `premises:` NAME: [min, max], replacing the model's sectors.
void parse_premises(const Reader& r, const YAML::Node& v, model::ModelDescription& d) {
  if (!v.IsMap()) r.fail("premises", "must be a map of the model's premises, each [min, max]");
  for (const auto& kv : v) {
    const auto name = kv.first.as<std::string>();
    const auto it = std::find_if(d.premises.begin(), d.premises.end(), [&](const auto& p) { return p.name == name; });
    if (it == d.premises.end()) r.fail("premises." + name, "unknown key: model '" + d.name + "' has no premise " + name);
    const Eigen::VectorXd b = r.vector(kv.second, "premises." + name);
    if (b.size() != 2) r.fail("premises." + name, "must be [min, max], got " + std::to_string(b.size()) + " values");
    if (!b.allFinite()) r.fail("premises." + name, "bounds must be finite");
    if (!(b[0] < b[1])) r.fail("premises." + name, "lower bound must be < upper bound");
    it->min = b[0];
    it->max = b[1];
  }
}

// The model file as the system file names it (`model:` the name of a built-in model, or a model
// file's PATH relative to the system file; without the key the built-in quad-tilt-wing), with the
// system file's `vehicle:` (parameters) and `premises:` (sectors), its sizes within the limits.
// A built-in model is named by name alone, so a system file naming one can be copied anywhere
// (and read back from a recording).
model::ModelDescription read_config_model(const Reader& r, const YAML::Node& root, const std::string& base_dir,
                                          const std::optional<std::string>& recorded) {
  model::ModelDescription d;
  try {
    const std::string named = root["model"] ? r.text(root, "", "model", true, "") : kBuiltinModel;
    if (recorded) {
      d = model::read_description(*recorded, "model " + named + " (as recorded with the run)");
    } else if (named == kBuiltinModel) {
      d = model::read_description(std::string(builtin_model_text()), kBuiltinModelSource);
    } else {
      if (named.find('/') == std::string::npos && named.find('.') == std::string::npos)
        r.fail("model", "no built-in model '" + named + "' (built in: " + kBuiltinModel +
                            "; a model file is named by its path, NAME.yaml)");
      std::filesystem::path f = named;
      if (f.is_relative()) f = std::filesystem::path(base_dir) / f;
      std::ifstream in(f);
      if (!in) r.fail("model", "cannot open model file " + f.string());
      std::stringstream ss;
      ss << in.rdbuf();
      d = model::read_description(ss.str(), f.string());
    }
    model::validate(d);  // the sizes every other section is read with
  } catch (const model::ModelError& e) {
    throw ConfigError(r.source + ": model: " + e.what());
  }
  if (root["parameters"] && root["vehicle"]) r.fail("vehicle", "say it in parameters: only (vehicle: is its older name)");
  for (const char* key : {"parameters", "vehicle"}) {
    const auto v = root[key];
    if (!v) continue;
    for (const auto& [name, value] : parse_parameters(r, v, key, d))
      for (auto& p : d.parameters)
        if (p.name == name) p.value = value;
  }
  if (const auto v = root["premises"]) parse_premises(r, v, d);
  return d;
}

// The model built and checked for exactness with the inputs within the constraints.
std::shared_ptr<const model::Model> build_config_model(const Reader& r, const YAML::Node& root,
                                                       model::ModelDescription d, const MpcBounds& b) {
  const bool overridden = root["parameters"] || root["vehicle"] || root["premises"];
  model::CheckOptions o;
  o.u_min = b.u_min;
  o.u_max = b.u_max;
  try {
    return std::make_shared<const model::Model>(std::move(d), o);
  } catch (const model::ModelError& e) {
    throw ConfigError(r.source + (overridden ? ": model (with this file's parameters: and premises:): " : ": model: ") + e.what());
  }
}

void parse_scenario(const Reader& r, const YAML::Node& sc, const model::ModelDescription& m, Scenario& s) {
  const int nx = static_cast<int>(m.states.size()), nu = static_cast<int>(m.inputs.size()),
            ny = static_cast<int>(m.outputs.size());
  r.only_keys(sc, "scenario", {"name", "Ts", "steps", "x0", "u_prev0", "references"});
  s.name = r.text(sc, "scenario", "name", false, s.name);
  s.Ts = r.number(sc, "scenario", "Ts", true, 0.0);
  if (!(s.Ts > 0.0) || !std::isfinite(s.Ts)) r.fail("scenario.Ts", "must be finite and > 0");
  const long steps = r.integer(sc, "scenario", "steps", true, 0);
  if (steps < 1 || steps > 100000000) r.fail("scenario.steps", "must be in 1..1e8");
  s.steps = static_cast<int>(steps);
  s.x0 = r.sized(sc, "scenario", "x0", false, nx, "state", Eigen::VectorXd::Zero(nx));
  s.u_prev0 = r.sized(sc, "scenario", "u_prev0", false, nu, "input", Eigen::VectorXd::Zero(nu));
  if (!s.x0.allFinite()) r.fail("scenario.x0", "must be finite");
  if (!s.u_prev0.allFinite()) r.fail("scenario.u_prev0", "must be finite");
  const YAML::Node refs = r.child(sc, "scenario", "references", true);
  if (!refs.IsSequence() || refs.size() == 0) r.fail("scenario.references", "must be a non-empty list");
  s.references.clear();
  for (std::size_t i = 0; i < refs.size(); ++i) {
    const std::string k = "scenario.references[" + std::to_string(i) + "]";
    r.only_keys(refs[i], k, {"t", "y_des"});
    ReferenceStep rs;
    rs.t = r.number(refs[i], k, "t", true, 0.0);
    rs.y_des = r.sized(refs[i], k, "y_des", true, ny, "output");
    if (!std::isfinite(rs.t) || !rs.y_des.allFinite()) r.fail(k, "must be finite");
    if (!s.references.empty() && rs.t < s.references.back().t) r.fail(k + ".t", "references must be in time order");
    s.references.push_back(rs);
  }
}

void parse_constraints(const Reader& r, const YAML::Node& cs, const model::ModelDescription& m, MpcBounds& b) {
  const int nx = static_cast<int>(m.states.size()), nu = static_cast<int>(m.inputs.size());
  const double inf = std::numeric_limits<double>::infinity();
  r.only_keys(cs, "constraints", {"u_min", "u_max", "du_min", "du_max", "x_min", "x_max"});
  b.u_min = r.sized(cs, "constraints", "u_min", true, nu, "input");
  b.u_max = r.sized(cs, "constraints", "u_max", true, nu, "input");
  b.du_min = r.sized(cs, "constraints", "du_min", true, nu, "input");
  b.du_max = r.sized(cs, "constraints", "du_max", true, nu, "input");
  b.x_min = r.sized(cs, "constraints", "x_min", false, nx, "state", Eigen::VectorXd::Constant(nx, -inf));
  b.x_max = r.sized(cs, "constraints", "x_max", false, nx, "state", Eigen::VectorXd::Constant(nx, inf));
}

// mpc: output_weight, soft_constraints, qp.
void parse_mpc(const Reader& r, const YAML::Node& m, SystemConfig& c) {
  r.only_keys(m, "mpc", {"output_weight", "soft_constraints", "qp"});
  c.output_weight = r.number(m, "mpc", "output_weight", false, c.output_weight);
  if (const auto sw = m["soft_constraints"]) {
    r.only_keys(sw, "mpc.soft_constraints", {"linear", "quadratic"});
    c.soft.linear = r.number(sw, "mpc.soft_constraints", "linear", false, c.soft.linear);
    c.soft.quadratic = r.number(sw, "mpc.soft_constraints", "quadratic", false, c.soft.quadratic);
  }
  if (const auto q = m["qp"]) {
    r.only_keys(q, "mpc.qp", {"max_iterations", "tolerance", "warm_start"});
    c.qp.max_iterations = static_cast<int>(r.integer(q, "mpc.qp", "max_iterations", false, c.qp.max_iterations));
    c.qp.tolerance = r.number(q, "mpc.qp", "tolerance", false, c.qp.tolerance);
    c.qp.warm_start = r.boolean(q, "mpc.qp", "warm_start", c.qp.warm_start);
    if (c.qp.max_iterations < 1) r.fail("mpc.qp.max_iterations", "must be >= 1");
    if (!(c.qp.tolerance > 0)) r.fail("mpc.qp.tolerance", "must be > 0");
  }
}

void parse_integrator(const Reader& r, const YAML::Node& ig, IntegratorSettings& s) {
  r.only_keys(ig, "integrator", {"rtol", "atol", "max_steps"});
  s.rtol = r.number(ig, "integrator", "rtol", false, s.rtol);
  s.atol = r.number(ig, "integrator", "atol", false, s.atol);
  s.max_steps = r.integer(ig, "integrator", "max_steps", false, s.max_steps);
  if (!(s.rtol > 0) || !(s.atol > 0) || s.max_steps < 1) r.fail("integrator", "rtol, atol and max_steps must be > 0");
}

// tuning: {file: FILE} (relative to base_dir), or the tuning itself.
TuningSet parse_tuning_section(const Reader& r, const YAML::Node& tn, const std::string& base_dir,
                               const model::Model& m) {
  if (!(tn.IsMap() && tn["file"])) return parse_tuning_with(r, tn, "tuning", m);
  r.only_keys(tn, "tuning", {"file"});
  std::filesystem::path f = r.text(tn, "tuning", "file", true, "");
  if (f.is_relative()) f = std::filesystem::path(base_dir) / f;
  return load_tuning_file(f.string(), m);
}

// The checks across sections, after every section was read.
void validate_config(const Reader& r, const SystemConfig& c) {
  if (!(c.output_weight > 0) || !std::isfinite(c.output_weight)) r.fail("mpc.output_weight", "must be finite and > 0");
  if (!(c.soft.linear >= 0) || !(c.soft.quadratic > 0)) r.fail("mpc.soft_constraints", "linear >= 0, quadratic > 0");
  const auto& s = c.scenario;
  const auto& b = c.bounds;
  if (((s.u_prev0 - b.u_min).array() < 0).any() || ((b.u_max - s.u_prev0).array() < 0).any())
    r.fail("scenario.u_prev0", "must lie within constraints.u_min/u_max");
}

}  // namespace

SystemConfig parse_system_config(const std::string& text, const std::string& source, const std::string& base_dir,
                                 const std::optional<std::string>& recorded_model) {
  const Reader r{source};
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": malformed YAML: " + e.what());
  }
  r.only_keys(root, "", {"model", "parameters", "vehicle", "premises", "scenario", "constraints", "mpc", "integrator", "tuning",
                         "plant", "disturbances", "sensors"});
  SystemConfig c;
  c.source = source;
  c.source_text = text;
  model::ModelDescription d = read_config_model(r, root, base_dir, recorded_model);
  parse_scenario(r, r.child(root, "", "scenario", true), d, c.scenario);
  parse_constraints(r, r.child(root, "", "constraints", true), d, c.bounds);
  try {
    validate(c.bounds, static_cast<int>(d.inputs.size()), static_cast<int>(d.states.size()));  // before the model's checks sample the inputs within them
  } catch (const std::invalid_argument& e) {
    throw ConfigError(source + ": " + e.what());
  }
  if (const auto m = root["mpc"]) parse_mpc(r, m, c);
  if (const auto ig = root["integrator"]) parse_integrator(r, ig, c.integrator);
  c.model = build_config_model(r, root, std::move(d), c.bounds);
  c.tuning = parse_tuning_section(r, r.child(root, "", "tuning", true), base_dir, *c.model);
  c.plant = parse_plant_spec(r, root, *c.model);
  validate_config(r, c);
  return c;
}

SystemConfig load_system_config(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ConfigError(path + ": cannot open configuration file");
  std::stringstream ss;
  ss << f.rdbuf();
  const auto dir = std::filesystem::path(path).parent_path();
  return parse_system_config(ss.str(), path, dir.empty() ? "." : dir.string());
}

LinearModel vertex_model(const SystemConfig& cfg, int region) {
  if (region < 1 || region > cfg.model->nv()) throw std::out_of_range("vertex_model: region " + std::to_string(region));
  const model::Vertex& v = cfg.model->vertices()[static_cast<std::size_t>(region - 1)];
  LinearModel m;
  m.A = v.A;
  m.B = v.B;
  m.C = cfg.model->C();
  return m;
}

Eigen::VectorXd vertex_premises(const SystemConfig& cfg, int region) {
  return cfg.model->vertices().at(static_cast<std::size_t>(region - 1)).z;
}

LocalMpcProblem make_local_problem(const SystemConfig& cfg, const RegionTuning& tuning) {
  LocalMpcProblem p;
  p.model = discretize_zoh(vertex_model(cfg, tuning.region), cfg.scenario.Ts);
  p.tuning = tuning;
  p.bounds = cfg.bounds;
  p.soft = cfg.soft;
  p.output_weight = cfg.output_weight;
  return p;
}

}  // namespace tsmpc::control
