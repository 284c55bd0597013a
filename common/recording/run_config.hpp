#pragma once
// The run configuration: the JSON the plant publishes as RunInfo.config_json and the recorder
// stores in runs.config_json (in-process recordings write the same), and its reader.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace tsmpc::recording {

// RunInfo.config_json is a string<65536> in idl/tsmpc.idl.
inline constexpr std::size_t kRunInfoConfigJsonLimit = 65536;

struct RunConfig {
  std::string system_file;  // path of the system YAML the run was started with
  std::string mode;         // "lockstep" | "realtime"
  std::optional<std::int64_t> steps;
  std::optional<double> ts;
  std::optional<double> period;  // wall-clock period in s, 0 in lockstep
  std::string tuning_method;
  std::optional<std::string> system_yaml;  // the system file's text; absent when truncated
  bool system_yaml_truncated = false;
  std::string model_name;                 // the model the run flew (docs/models.md)
  std::string model_sha256;               // of the model file's text
  std::optional<std::string> model_yaml;  // the model file's text; absent when truncated
  bool model_yaml_truncated = false;

  // {"system_file", "mode", "steps", "ts", "period", "tuning_method", "system_yaml", "model_name",
  // "model_sha256", "model_yaml"} (members without a value left out). When that is longer than
  // `limit` bytes, "model_yaml" is left out and "model_yaml_truncated": true written instead, then
  // the same for "system_yaml" (the other members are small).
  std::string to_json(std::size_t limit = std::string::npos) const;
  // nullopt if `json` is not a JSON object (older runs stored the bare YAML text). A member of
  // another type than the writer's counts as absent.
  static std::optional<RunConfig> from_json(std::string_view json);
};

}  // namespace tsmpc::recording

