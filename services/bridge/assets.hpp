#pragma once
// What the bridge serves from its own binary (embedded at build time by embed.cmake): the web
// page (services/bridge/www) and idl/tsmpc.idl, the schema of every channel.
#include <string_view>
#include <vector>

namespace tsmpc::bridge {

struct Asset {
  std::string_view path;          // "/index.html"
  std::string_view content_type;  // "text/html; charset=utf-8"
  const char* data;
  std::size_t size;
};
const std::vector<Asset>& assets();
// idl/tsmpc.idl as it is: self-contained (no preprocessor directive), what Foxglove's omgidl
// parser reads.
std::string_view idl_text();

}  // namespace tsmpc::bridge
