#pragma once
// Command-line checks whose refusals read as a person would write the bound: CLI11's
// PositiveNumber says "not in range 0.000000 to 1797693134862315708...", the largest double in
// full. CLI11 puts the option's name in front: "--steps: must be >= 1, got 0".
#include <CLI/CLI.hpp>

#include <charconv>
#include <cstdlib>
#include <string>
#include <string_view>

namespace tsmpc::cli {

// The environment variables tsmpc programs read, each one the default of an option: the one
// place where the environment becomes settings (docs/operations.md, "Environment"). The
// libraries read none; Fast DDS itself reads FASTRTPS_DEFAULT_PROFILES_FILE and ROS_DISCOVERY_SERVER.
struct EnvironmentOption {
  const char* variable;  ///< e.g. TSMPC_SECURITY_DIR
  const char* option;    ///< the option it is the default of, e.g. --security-dir
};
inline constexpr EnvironmentOption kEnvironmentOptions[] = {
    {"TSMPC_DEPLOYMENT", "--deployment"},
    {"TSMPC_SECURITY_DIR", "--security-dir"},
    {"TSMPC_SECURITY_IDENTITY", "--security-identity"},
    {"TSMPC_INSECURE_NETWORK", "--insecure-network"},
    // The tools' (tsmpcctl, tsmpc-replay, tsmpc-reproduce): the services get --domain on their command line.
    {"TSMPC_DOMAIN", "--domain"},
};
// The variable of `option` in kEnvironmentOptions (nullptr when none).
inline const char* environment_variable(const char* option) {
  for (const auto& e : kEnvironmentOptions)
    if (std::string_view(e.option) == option) return e.variable;
  return nullptr;
}

namespace detail {
inline std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}
// The value as a number, or nullopt if it is none (CLI11 then refuses its type).
inline bool parse(const std::string& text, double& v) {
  char* end = nullptr;
  v = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0';
}
}  // namespace detail

// The value must be >= `lo` (for a count: at_least(1)).
inline CLI::Validator at_least(double lo) {
  return CLI::Validator(
      [lo](std::string& text) {
        double v = 0;
        if (!detail::parse(text, v)) return std::string();  // not a number: the type check says so
        return v >= lo ? std::string() : "must be >= " + detail::shortest(lo) + ", got " + text;
      },
      ">= " + detail::shortest(lo));
}

// The value must be > 0 (a duration, a scale).
inline CLI::Validator positive() {
  return CLI::Validator(
      [](std::string& text) {
        double v = 0;
        if (!detail::parse(text, v)) return std::string();
        return v > 0 ? std::string() : "must be > 0, got " + text;
      },
      "> 0");
}

}  // namespace tsmpc::cli
