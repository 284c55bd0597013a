#pragma once
// A run's model on the wire: what the plant announces of it in RunInfo (names, units, sizes), and
// the model a reader of a run (the recorder, the exports) rebuilds from the model file's text the
// run's configuration carries. Per-step path: no.
#include <memory>
#include <string>
#include <string_view>

#include <tsmpc.h>

#include "model/model.hpp"

namespace tsmpc::loop {

/// Fills ri's model, states, inputs, outputs, premises and vertices from m.
void describe(const model::Model& m, tsmpc::msg::RunInfo& ri);

/// The model of a run whose configuration (RunInfo.config_json, runs.config_json;
/// recording/run_config.hpp) is `config_json`: its model file's text, or the built-in model when
/// it carries none (runs recorded before model files). Throws std::invalid_argument naming `run`
/// when the text was left out (too long) or is not a model.
std::shared_ptr<const model::Model> recorded_model(std::string_view config_json, const std::string& run);

}  // namespace tsmpc::loop
