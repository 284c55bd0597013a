#include "recording/run_config.hpp"

#include <nlohmann/json.hpp>

namespace tsmpc::recording {

using nlohmann::json;

// nlohmann's conversions (found by argument-dependent lookup).
void to_json(json& j, const RunConfig& c) {
  j = json{{"system_file", c.system_file}, {"mode", c.mode}, {"tuning_method", c.tuning_method}};
  if (c.steps) j["steps"] = *c.steps;
  if (c.ts) j["ts"] = *c.ts;
  if (c.period) j["period"] = *c.period;
  if (c.system_yaml) j["system_yaml"] = *c.system_yaml;
  if (c.system_yaml_truncated) j["system_yaml_truncated"] = true;
  if (!c.model_name.empty()) j["model_name"] = c.model_name;
  if (!c.model_sha256.empty()) j["model_sha256"] = c.model_sha256;
  if (c.model_yaml) j["model_yaml"] = *c.model_yaml;
  if (c.model_yaml_truncated) j["model_yaml_truncated"] = true;
}

void from_json(const json& j, RunConfig& c) {
  c = RunConfig{};
  auto text = [&](const char* key) -> std::optional<std::string> {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_string()) return std::nullopt;
    return it->get<std::string>();
  };
  c.system_file = text("system_file").value_or("");
  c.mode = text("mode").value_or("");
  c.tuning_method = text("tuning_method").value_or("");
  c.system_yaml = text("system_yaml");
  c.model_name = text("model_name").value_or("");
  c.model_sha256 = text("model_sha256").value_or("");
  c.model_yaml = text("model_yaml");
  if (const auto it = j.find("steps"); it != j.end() && it->is_number_integer()) c.steps = it->get<std::int64_t>();
  if (const auto it = j.find("ts"); it != j.end() && it->is_number()) c.ts = it->get<double>();
  if (const auto it = j.find("period"); it != j.end() && it->is_number()) c.period = it->get<double>();
  for (auto [key, flag] : {std::pair{"system_yaml_truncated", &c.system_yaml_truncated},
                           std::pair{"model_yaml_truncated", &c.model_yaml_truncated}})
    if (const auto it = j.find(key); it != j.end() && it->is_boolean()) *flag = it->get<bool>();
}

std::string RunConfig::to_json(std::size_t limit) const {
  json j = *this;
  std::string s = j.dump();
  for (const std::string key : {"model_yaml", "system_yaml"}) {
    if (s.size() <= limit || !j.contains(key)) continue;
    j.erase(key);
    j[key + "_truncated"] = true;
    s = j.dump();
  }
  return s;
}

std::optional<RunConfig> RunConfig::from_json(std::string_view text) {
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  return j.get<RunConfig>();
}

}  // namespace tsmpc::recording
