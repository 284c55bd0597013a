#pragma once
// What the bridge serves from its own binary (embedded at build time by embed.cmake): the web
// page (services/bridge/www) and idl/tsmpc.idl, the schema of every channel.
#include <string_view>
#include <vector>

#include "view/site.hpp"

namespace tsmpc::bridge {

using Asset = view::Asset;  // served by view::serve_asset
const std::vector<Asset>& assets();
// idl/tsmpc.idl as it is: self-contained (no preprocessor directive), what Foxglove's omgidl
// parser reads.
std::string_view idl_text();

}  // namespace tsmpc::bridge
