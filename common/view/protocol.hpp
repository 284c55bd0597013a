#pragma once
// The Foxglove WebSocket protocol (subprotocol foxglove.websocket.v1, also foxglove.sdk.v1), the
// server side as the bridge speaks it: JSON text messages (serverInfo, advertise, status) built
// here, the client's JSON messages (subscribe, unsubscribe) parsed here with a clear error for
// anything else, and the binary message-data frame. No network code (ws_server.hpp does that).
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace tsmpc::view {

inline constexpr const char* kSubprotocol = "foxglove.websocket.v1";
inline constexpr const char* kSdkSubprotocol = "foxglove.sdk.v1";
// The subprotocol the server selects among those the client offers; nullopt when none is ours.
std::optional<std::string> choose_subprotocol(const std::vector<std::string>& offered);

// One advertised channel: one DDS topic, its samples' CDR bytes against an OMG IDL schema.
struct Channel {
  uint32_t id = 0;          // channel id, 1.. (stable for the bridge's lifetime)
  std::string topic;        // DDS topic name, e.g. "tsmpc/plant_state"
  std::string schema_name;  // fully qualified IDL type, e.g. "tsmpc::msg::PlantState"
  std::string schema;       // the self-contained IDL text (every type of idl/tsmpc.idl)
  bool durable = false;     // a client that subscribes gets the newest sample of each instance
                            // first, as a TRANSIENT_LOCAL reader joining late would (RunInfo)
};

enum class StatusLevel { info = 0, warning = 1, error = 2 };

std::string server_info_json(const std::string& name, const std::string& session_id,
                             const std::vector<std::pair<std::string, std::string>>& metadata);
// encoding "cdr", schemaEncoding "omgidl".
std::string advertise_json(const std::vector<Channel>& channels);
std::string status_json(StatusLevel level, const std::string& message);

struct Subscribe {
  struct Item {
    uint32_t subscription_id;
    uint32_t channel_id;
  };
  std::vector<Item> items;
};
struct Unsubscribe {
  std::vector<uint32_t> subscription_ids;
};
// A client message we do not serve (advertise, getParameters, ...): answered with a status error.
struct Unsupported {
  std::string op;
};
struct ParseError {
  std::string message;  // names what is wrong: "not JSON", "subscriptions[1].channelId ..."
};
using ClientMessage = std::variant<Subscribe, Unsubscribe, Unsupported, ParseError>;
ClientMessage parse_client_message(std::string_view text);

// Binary message data: opcode 0x01, u32 subscription id, u64 receive time (ns), payload; little endian.
inline constexpr uint8_t kMessageDataOpcode = 0x01;
inline constexpr size_t kMessageDataHeader = 1 + 4 + 8;
void message_data_frame(uint32_t subscription_id, uint64_t receive_time_ns, const uint8_t* payload, size_t size,
                        std::vector<uint8_t>& out);

}  // namespace tsmpc::view
