// Typed reads out of a YAML tree for the project's input files (system configs, campaign files).
// Every error is a ConfigError "SOURCE: KEY: what", KEY the dotted path of the offending value.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cmath>
#include <initializer_list>
#include <set>
#include <string>

#include "control/config.hpp"

namespace tsmpc::control {

struct YamlReader {
  std::string source;          // the file (or label) named first in every error
  bool finite_only = false;    // true: +-inf is refused as a number too (NaN always is)

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw ConfigError(source + ": " + key + ": " + what);
  }

  static std::string join(const std::string& a, const char* b) { return a.empty() ? b : a + "." + b; }

  void only_keys(const YAML::Node& n, const std::string& key, std::initializer_list<const char*> allowed) const {
    if (!n.IsMap()) fail(key.empty() ? "(top level)" : key, "must be a map");
    const std::set<std::string> ok(allowed.begin(), allowed.end());
    for (const auto& kv : n) {
      const auto k = kv.first.as<std::string>();
      if (!ok.count(k)) fail(key.empty() ? k : key + "." + k, "unknown key");
    }
  }

  YAML::Node child(const YAML::Node& n, const std::string& key, const char* name, bool required) const {
    const YAML::Node c = n[name];
    if (!c && required) fail(join(key, name), "missing required key");
    return c;
  }

  double number(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(key, "must be a number");
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(key, "must be a number, got '" + n.Scalar() + "'");
    }
    if (std::isnan(v)) fail(key, "is NaN");
    if (finite_only && !std::isfinite(v)) fail(key, "must be finite");
    return v;
  }

  double number(const YAML::Node& parent, const std::string& key, const char* name, bool required, double def) const {
    const YAML::Node c = child(parent, key, name, required);
    return c ? number(c, join(key, name)) : def;
  }
  double number(const YAML::Node& parent, const std::string& key, const char* name, double def) const {
    return number(parent, key, name, false, def);
  }

  long integer(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(key, "must be an integer");
    try {
      return n.as<long>();
    } catch (const YAML::Exception&) {
      fail(key, "must be an integer, got '" + n.Scalar() + "'");
    }
  }

  long integer(const YAML::Node& parent, const std::string& key, const char* name, bool required, long def) const {
    const YAML::Node c = child(parent, key, name, required);
    return c ? integer(c, join(key, name)) : def;
  }
  long integer(const YAML::Node& parent, const std::string& key, const char* name, long def) const {
    return integer(parent, key, name, false, def);
  }

  bool boolean(const YAML::Node& parent, const std::string& key, const char* name, bool def) const {
    const YAML::Node c = parent[name];
    if (!c) return def;
    try {
      return c.as<bool>();
    } catch (const YAML::Exception&) {
      fail(join(key, name), "must be true or false");
    }
  }

  std::string text(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(key, "must be a string");
    return n.Scalar();
  }

  std::string text(const YAML::Node& parent, const std::string& key, const char* name, bool required,
                   const std::string& def) const {
    const YAML::Node c = child(parent, key, name, required);
    return c ? text(c, join(key, name)) : def;
  }

  Eigen::VectorXd vector(const YAML::Node& n, const std::string& key) const {
    if (!n.IsSequence()) fail(key, "must be a list of numbers");
    Eigen::VectorXd v(n.size());
    for (std::size_t i = 0; i < n.size(); ++i) v[i] = number(n[i], key + "[" + std::to_string(i) + "]");
    return v;
  }

  /// A list of exactly n numbers (`what`: one per what, for the message), or def when absent and
  /// not required.
  Eigen::VectorXd sized(const YAML::Node& parent, const std::string& key, const char* name, bool required, int n,
                        const char* what, const Eigen::VectorXd& def = {}) const {
    const YAML::Node c = child(parent, key, name, required);
    if (!c) return def;
    const Eigen::VectorXd v = vector(c, join(key, name));
    if (v.size() != n)
      fail(join(key, name), "must have " + std::to_string(n) + (n == 1 ? " entry" : " entries") + " (one per " + what +
                                " of the model), got " +
                                std::to_string(v.size()));
    return v;
  }
};

}  // namespace tsmpc::control
