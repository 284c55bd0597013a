#pragma once
// The model file (YAML, deploy/models/NAME.yaml; keys in docs/models.md) read into a Model.
#include <filesystem>
#include <string>

#include "model/model.hpp"

namespace tsmpc::model {

/// Reads, validates, compiles and checks `path`. Throws ModelError "PATH: KEY: what".
Model load_model(const std::filesystem::path& path, const CheckOptions& options = {});

/// The same for a model file's text; `source` names it in errors.
Model parse_model(const std::string& text, const std::string& source, const CheckOptions& options = {});

/// Only the reading: the file's keys into a description, nothing compiled or checked beyond the
/// YAML's shape (which keys, lists and maps, numbers, each state's dynamics once).
ModelDescription read_description(const std::string& text, const std::string& source);

}  // namespace tsmpc::model
