#pragma once
// The names of every DDS topic of the system, below both the DDS layer (common/dds maps them to
// the IDL's types) and the services' decisions (common/loop names them in refusals).

namespace tsmpc::deploy::topic {
inline constexpr const char* plant_state = "tsmpc/plant_state";
inline constexpr const char* membership = "tsmpc/membership";
inline constexpr const char* local_control = "tsmpc/local_control";
inline constexpr const char* command = "tsmpc/command";
inline constexpr const char* controller_config = "tsmpc/controller_config";
inline constexpr const char* run_event = "tsmpc/run_event";
// RunEvent samples of the per-step kinds (is_diagnostic): read by the recorder and tools only.
inline constexpr const char* run_diagnostic = "tsmpc/run_diagnostic";
inline constexpr const char* run_info = "tsmpc/run_info";
inline constexpr const char* admin_request = "tsmpc/admin_request";  // tsmpcctl, swap, standby
inline constexpr const char* admin_reply = "tsmpc/admin_reply";
// The recorder's batches of the loop samples it recorded, for observers (the bridge).
inline constexpr const char* loop_batch = "tsmpc/loop_batch";

// Every topic above, for tables that must name each one.
inline constexpr const char* all[] = {plant_state, membership,    local_control, command,     controller_config,
                                      run_event,   run_diagnostic, run_info,     admin_request, admin_reply,
                                      loop_batch};
}  // namespace tsmpc::deploy::topic
