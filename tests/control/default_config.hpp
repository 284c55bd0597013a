#pragma once
// The default scenario's system configuration, as the deployment loads it.
#include "control/config.hpp"

namespace tsmpc::test {
inline control::SystemConfig default_config() {
  return control::load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
}
}  // namespace tsmpc::test
