#include "view/protocol.hpp"

#include <algorithm>
#include <limits>

#include <nlohmann/json.hpp>

namespace tsmpc::view {

using nlohmann::json;

std::optional<std::string> choose_subprotocol(const std::vector<std::string>& offered) {
  // Newer Foxglove clients offer only foxglove.sdk.v1; both names are the same protocol here.
  for (const char* ours : {kSubprotocol, kSdkSubprotocol})
    if (std::find(offered.begin(), offered.end(), ours) != offered.end()) return std::string(ours);
  return std::nullopt;
}

std::string server_info_json(const std::string& name, const std::string& session_id,
                             const std::vector<std::pair<std::string, std::string>>& metadata) {
  json meta = json::object();
  for (const auto& [k, v] : metadata) meta[k] = v;
  return json{{"op", "serverInfo"},       {"name", name},     {"capabilities", json::array()},
              {"supportedEncodings", json::array()}, {"metadata", meta}, {"sessionId", session_id}}
      .dump();
}

std::string advertise_json(const std::vector<Channel>& channels) {
  json list = json::array();
  for (const auto& c : channels)
    list.push_back({{"id", c.id}, {"topic", c.topic}, {"encoding", "cdr"}, {"schemaName", c.schema_name},
                    {"schema", c.schema}, {"schemaEncoding", "omgidl"}});
  return json{{"op", "advertise"}, {"channels", list}}.dump();
}

std::string status_json(StatusLevel level, const std::string& message) {
  return json{{"op", "status"}, {"level", static_cast<int>(level)}, {"message", message}}.dump();
}

namespace {

// A JSON unsigned integer that fits u32, else an error naming `where`.
std::optional<std::string> get_u32(const json& j, const char* key, const std::string& where, uint32_t& out) {
  const auto it = j.find(key);
  if (it == j.end()) return where + "." + key + " is missing";
  if (!it->is_number_integer() || it->get<int64_t>() < 0 ||
      it->get<int64_t>() > static_cast<int64_t>(std::numeric_limits<uint32_t>::max()))
    return where + "." + key + " is not an unsigned 32-bit integer";
  out = static_cast<uint32_t>(it->get<int64_t>());
  return std::nullopt;
}

}  // namespace

ClientMessage parse_client_message(std::string_view text) {
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return ParseError{"not JSON"};
  if (!j.is_object()) return ParseError{"not a JSON object"};
  const auto op = j.find("op");
  if (op == j.end() || !op->is_string()) return ParseError{"no \"op\" string"};
  const std::string name = op->get<std::string>();
  if (name == "subscribe") {
    const auto subs = j.find("subscriptions");
    if (subs == j.end() || !subs->is_array()) return ParseError{"subscribe: \"subscriptions\" is not an array"};
    Subscribe s;
    for (size_t i = 0; i < subs->size(); ++i) {
      const json& item = (*subs)[i];
      const std::string where = "subscribe: subscriptions[" + std::to_string(i) + "]";
      if (!item.is_object()) return ParseError{where + " is not an object"};
      Subscribe::Item it{};
      if (auto e = get_u32(item, "id", where, it.subscription_id)) return ParseError{*e};
      if (auto e = get_u32(item, "channelId", where, it.channel_id)) return ParseError{*e};
      s.items.push_back(it);
    }
    return s;
  }
  if (name == "unsubscribe") {
    const auto ids = j.find("subscriptionIds");
    if (ids == j.end() || !ids->is_array()) return ParseError{"unsubscribe: \"subscriptionIds\" is not an array"};
    Unsubscribe u;
    for (size_t i = 0; i < ids->size(); ++i) {
      const json& v = (*ids)[i];
      if (!v.is_number_integer() || v.get<int64_t>() < 0 ||
          v.get<int64_t>() > static_cast<int64_t>(std::numeric_limits<uint32_t>::max()))
        return ParseError{"unsubscribe: subscriptionIds[" + std::to_string(i) + "] is not an unsigned 32-bit integer"};
      u.subscription_ids.push_back(static_cast<uint32_t>(v.get<int64_t>()));
    }
    return u;
  }
  return Unsupported{name};
}

void message_data_frame(uint32_t subscription_id, uint64_t receive_time_ns, const uint8_t* payload, size_t size,
                        std::vector<uint8_t>& out) {
  out.resize(kMessageDataHeader + size);
  out[0] = kMessageDataOpcode;
  for (int i = 0; i < 4; ++i) out[1 + i] = static_cast<uint8_t>(subscription_id >> (8 * i));
  for (int i = 0; i < 8; ++i) out[5 + i] = static_cast<uint8_t>(receive_time_ns >> (8 * i));
  std::copy(payload, payload + size, out.begin() + kMessageDataHeader);
}

}  // namespace tsmpc::view
