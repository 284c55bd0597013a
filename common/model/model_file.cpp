#include "model/model_file.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <initializer_list>
#include <set>
#include <sstream>
#include <stdexcept>

#include "model/fail.hpp"

namespace tsmpc::model {

namespace {

using detail::fail;

std::string at(const std::string& key, std::size_t i) { return key + "[" + std::to_string(i) + "]"; }

void only_keys(const YAML::Node& n, const std::string& key, std::initializer_list<const char*> allowed) {
  if (!n.IsMap()) fail(key, "must be a map");
  const std::set<std::string> ok(allowed.begin(), allowed.end());
  std::set<std::string> seen;
  for (const auto& kv : n) {
    const auto k = kv.first.as<std::string>();
    const std::string path = key.empty() ? k : key + "." + k;
    if (!ok.count(k)) fail(path, "unknown key");
    if (!seen.insert(k).second) fail(path, "given twice");
  }
}

YAML::Node required(const YAML::Node& n, const std::string& key, const char* name) {
  const YAML::Node c = n[name];
  if (!c) fail(key.empty() ? name : key + "." + name, "missing");
  return c;
}

std::string text(const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) fail(key, "must be a string");
  return n.Scalar();
}

std::string optional_text(const YAML::Node& n, const char* name) { return n[name] ? n[name].Scalar() : ""; }

double number(const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) fail(key, "must be a number");
  try {
    return n.as<double>();  // NaN and inf pass here and are refused by name in the checks
  } catch (const YAML::Exception&) {
    fail(key, "must be a number, got '" + n.Scalar() + "'");
  }
}

YAML::Node list(const YAML::Node& n, const std::string& key) {
  if (!n.IsSequence()) fail(key, "must be a list");
  return n;
}

template <class Read>
auto entries(const YAML::Node& n, const std::string& key, std::initializer_list<const char*> keys, Read read) {
  std::vector<decltype(read(n, key))> out;
  for (std::size_t i = 0; i < list(n, key).size(); ++i) {
    only_keys(n[i], at(key, i), keys);
    out.push_back(read(n[i], at(key, i)));
  }
  return out;
}

std::vector<State> read_states(const YAML::Node& n) {
  return entries(n, "states", {"name", "unit", "min", "max"}, [](const YAML::Node& e, const std::string& k) {
    return State{text(required(e, k, "name"), k + ".name"), optional_text(e, "unit"),
                 number(required(e, k, "min"), k + ".min"), number(required(e, k, "max"), k + ".max")};
  });
}

std::vector<Input> read_inputs(const YAML::Node& n) {
  return entries(n, "inputs", {"name", "unit"}, [](const YAML::Node& e, const std::string& k) {
    return Input{text(required(e, k, "name"), k + ".name"), optional_text(e, "unit")};
  });
}

std::vector<Output> read_outputs(const YAML::Node& n) {
  return entries(n, "outputs", {"name", "unit", "expr"}, [](const YAML::Node& e, const std::string& k) {
    return Output{text(required(e, k, "name"), k + ".name"), optional_text(e, "unit"),
                  text(required(e, k, "expr"), k + ".expr")};
  });
}

std::vector<Premise> read_premises(const YAML::Node& n) {
  if (!n) return {};  // a linear model: one vertex
  return entries(n, "premises", {"name", "expr", "min", "max"}, [](const YAML::Node& e, const std::string& k) {
    return Premise{text(required(e, k, "name"), k + ".name"), text(required(e, k, "expr"), k + ".expr"),
                   number(required(e, k, "min"), k + ".min"), number(required(e, k, "max"), k + ".max")};
  });
}

std::vector<Parameter> read_parameters(const YAML::Node& n) {
  std::vector<Parameter> out;
  if (!n) return out;
  if (!n.IsMap()) fail("parameters", "must be a map name: number");
  std::set<std::string> seen;
  for (const auto& kv : n) {
    const auto name = kv.first.as<std::string>();
    if (!seen.insert(name).second) fail("parameters." + name, "given twice");
    out.push_back({name, number(kv.second, "parameters." + name)});
  }
  return out;
}

// One entry per state, in the states' order, whatever the file's order.
std::vector<std::string> read_dynamics(const YAML::Node& n, const std::vector<State>& states) {
  if (!n.IsMap()) fail("dynamics", "must be a map state: expression");
  std::vector<std::string> out(states.size());
  std::vector<bool> given(states.size(), false);
  for (const auto& kv : n) {
    const auto name = kv.first.as<std::string>();
    std::size_t i = 0;
    while (i < states.size() && states[i].name != name) ++i;
    if (i == states.size()) fail("dynamics." + name, "not a state (each entry is dx/dt of one state)");
    if (given[i]) fail("dynamics." + name, "given twice");
    given[i] = true;
    out[i] = text(kv.second, "dynamics." + name);
  }
  for (std::size_t i = 0; i < states.size(); ++i)
    if (!given[i]) fail("dynamics." + states[i].name, "missing (each state needs its dx/dt)");
  return out;
}

std::vector<std::vector<std::string>> read_matrix(const YAML::Node& n, const std::string& key) {
  std::vector<std::vector<std::string>> out;
  for (std::size_t r = 0; r < list(n, key).size(); ++r) {
    const YAML::Node row = list(n[r], at(key, r));
    out.emplace_back();
    for (std::size_t c = 0; c < row.size(); ++c) out.back().push_back(text(row[c], at(at(key, r), c)));
  }
  return out;
}

ModelDescription read(const YAML::Node& root) {
  only_keys(root, "", {"name", "states", "inputs", "outputs", "parameters", "dynamics", "premises", "quasi_lpv"});
  ModelDescription d;
  d.name = text(required(root, "", "name"), "name");
  d.states = read_states(required(root, "", "states"));
  d.inputs = read_inputs(required(root, "", "inputs"));
  d.outputs = read_outputs(required(root, "", "outputs"));
  d.parameters = read_parameters(root["parameters"]);
  d.dynamics = read_dynamics(required(root, "", "dynamics"), d.states);
  d.premises = read_premises(root["premises"]);
  const YAML::Node lpv = required(root, "", "quasi_lpv");
  only_keys(lpv, "quasi_lpv", {"A", "B"});
  d.A = read_matrix(required(lpv, "quasi_lpv", "A"), "quasi_lpv.A");
  d.B = read_matrix(required(lpv, "quasi_lpv", "B"), "quasi_lpv.B");
  return d;
}

}  // namespace

ModelDescription read_description(const std::string& text, const std::string& source) {
  try {
    ModelDescription d = read(YAML::Load(text));
    d.source = source;
    d.text = text;
    return d;
  } catch (const YAML::ParserException& e) {
    throw ModelError(source + ": line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  } catch (const std::invalid_argument& e) {
    throw ModelError(source + ": " + e.what());
  }
}

Model parse_model(const std::string& text, const std::string& source, const CheckOptions& options) {
  return Model(read_description(text, source), options);
}

Model load_model(const std::filesystem::path& path, const CheckOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ModelError(path.string() + ": cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_model(text.str(), path.string(), options);
}

}  // namespace tsmpc::model
