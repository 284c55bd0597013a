#include "view/site.hpp"

#include <utility>

#include "deploy/topics.hpp"

namespace tsmpc::view {

std::vector<Channel> bridge_channels(const std::string& idl) {
  namespace topic = deploy::topic;
  const std::pair<const char*, const char*> topics[] = {{topic::plant_state, "tsmpc::msg::PlantState"},
                                                        {topic::membership, "tsmpc::msg::Membership"},
                                                        {topic::local_control, "tsmpc::msg::LocalControl"},
                                                        {topic::command, "tsmpc::msg::Command"},
                                                        {topic::controller_config, "tsmpc::msg::ControllerConfig"},
                                                        {topic::run_info, "tsmpc::msg::RunInfo"},
                                                        {topic::run_event, "tsmpc::msg::RunEvent"},
                                                        {topic::run_diagnostic, "tsmpc::msg::RunEvent"},
                                                        {topic::admin_request, "tsmpc::msg::AdminRequest"},
                                                        {topic::admin_reply, "tsmpc::msg::AdminReply"}};
  std::vector<Channel> channels;
  for (const auto& [t, schema] : topics) {
    const std::string name = t;
    const bool durable = name == topic::run_info || name == topic::controller_config;
    channels.push_back({static_cast<uint32_t>(channels.size() + 1), name, schema, idl, durable});
  }
  return channels;
}

HttpReply serve_asset(const std::string& resource, const std::vector<Asset>& assets) {
  std::string path = resource.substr(0, resource.find('?'));
  if (path == "/") path = "/index.html";
  for (const auto& a : assets)
    if (a.path == path) return HttpReply{200, std::string(a.content_type), std::string(a.data, a.size)};
  return HttpReply{404, "text/plain", "not found: " + path + "\n"};
}

bool is_loopback(const std::string& address) {
  return address.rfind("127.", 0) == 0 || address == "::1" || address == "localhost";
}

}  // namespace tsmpc::view
