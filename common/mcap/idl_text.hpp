#pragma once
// The project's IDL (idl/tsmpc.idl) as one self-contained text, compiled in at build time: the
// `omgidl` schema of every tsmpc type for MCAP files and Foxglove (it has no #include and no
// preprocessor directive; Foxglove's parser reads its comments).
#include <string_view>

namespace tsmpc::mcap {

std::string_view idl_text();
// A type's schema name is its PubSubType's name, the fully-qualified IDL name
// ("tsmpc::msg::PlantState").

}  // namespace tsmpc::mcap
