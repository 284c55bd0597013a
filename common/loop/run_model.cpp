#include "loop/run_model.hpp"

#include <stdexcept>

#include "control/config.hpp"
#include "model/model_file.hpp"
#include "recording/run_config.hpp"

namespace tsmpc::loop {

namespace {

template <class Item, class Seq>
void channels(const std::vector<Item>& items, Seq& out) {
  out.clear();
  for (const auto& i : items) {
    tsmpc::msg::Channel c;
    c.name(i.name);  // model::validate bounds names and units to the channel's strings
    c.unit(i.unit);
    out.push_back(c);
  }
}

}  // namespace

void describe(const model::Model& m, tsmpc::msg::RunInfo& ri) {
  ri.model(m.name());
  channels(m.states(), ri.states());
  channels(m.inputs(), ri.inputs());
  channels(m.outputs(), ri.outputs());
  ri.premises(static_cast<uint16_t>(m.np()));
  ri.vertices(static_cast<uint16_t>(m.nv()));
}

std::shared_ptr<const model::Model> recorded_model(std::string_view config_json, const std::string& run) {
  const auto c = recording::RunConfig::from_json(config_json);
  if (c && c->model_yaml_truncated)
    throw std::invalid_argument(run + ": its configuration left the model file's text out (too long)");
  try {
    if (c && c->model_yaml) return std::make_shared<const model::Model>(model::parse_model(*c->model_yaml, run + "'s model"));
    return std::make_shared<const model::Model>(
        model::parse_model(std::string(control::builtin_model_text()), control::kBuiltinModelSource));
  } catch (const std::exception& e) {
    throw std::invalid_argument(run + ": " + e.what());
  }
}

}  // namespace tsmpc::loop
