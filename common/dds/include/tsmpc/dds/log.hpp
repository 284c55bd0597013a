#pragma once
// Logging with the service name in every line (stderr, spdlog).
#include <memory>
#include <string>

#include <spdlog/spdlog.h>

namespace tsmpc::dds {

// Creates the logger "name", makes it spdlog's default and returns it.
// level: trace, debug, info, warn, error, critical, off. Throws std::invalid_argument.
std::shared_ptr<spdlog::logger> make_logger(const std::string& name, const std::string& level = "info");

}  // namespace tsmpc::dds
