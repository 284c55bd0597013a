#pragma once
// What the bridge serves and to whom: its channels (one per tsmpc topic, the durable ones as their
// DDS topics), its page's files by URL path, and which listen addresses stay on this host. No
// network or DDS code.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "view/protocol.hpp"
#include "view/ws_server.hpp"

namespace tsmpc::view {

// The bridge's channels, ids 1.. in a fixed order, each schema the whole `idl` text. run_info and
// controller_config are durable, as their TRANSIENT_LOCAL topics (written once per run or worker):
// a client that subscribes during a run gets them first, so a page opened late knows the run's Ts.
std::vector<Channel> bridge_channels(const std::string& idl);

// One file of the page, embedded in the binary (services/bridge/embed.cmake).
struct Asset {
  std::string_view path;          // "/index.html"
  std::string_view content_type;  // "text/html; charset=utf-8"
  const char* data;
  std::size_t size;
};
// The reply to a GET of `resource` (its query ignored; "/" is "/index.html"): the asset, or a 404
// naming the path.
HttpReply serve_asset(const std::string& resource, const std::vector<Asset>& assets);

// Whether an address keeps the bridge on this host (any other needs --allow-remote).
bool is_loopback(const std::string& address);

}  // namespace tsmpc::view
