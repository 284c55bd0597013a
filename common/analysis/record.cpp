// record_closed_loop: an in-process run written in the recorder's schema.
#include <nlohmann/json.hpp>

#include "analysis/analysis.hpp"
#include "control/method_class.hpp"
#include "recording/run_config.hpp"

namespace tsmpc::analysis {

namespace {

std::string lambda_json(const Eigen::VectorXd& lambda) {
  std::vector<double> v(lambda.data(), lambda.data() + lambda.size());
  return nlohmann::json(v).dump();
}

// An Eigen vector's values as a row's array.
template <class V>
std::vector<double> values(const V& v) {
  return {v.data(), v.data() + v.size()};
}

}  // namespace

std::vector<std::string> default_controller_ids(const control::TuningSet& tuning) {
  std::vector<std::string> ids;
  for (std::size_t j = 0; j < tuning.regions.size(); ++j) ids.push_back(tuning.method + "-r" + std::to_string(j + 1));
  return ids;
}

namespace {

recording::ControllerConfigRow config_row(int region, const std::string& id, const std::string& method,
                                          const control::RegionTuning& t, std::int64_t received_step) {
  recording::ControllerConfigRow c;
  c.region = region;
  c.controller_id = id;
  c.method = control::method_class(method);
  c.nc = t.nc;
  c.np = t.np;
  c.lambda_json = lambda_json(t.lambda);
  c.strength = 0;
  c.received_step = received_step;
  return c;
}

// The swaps of step k: a controller_config row and a controller_change event each; `active`
// follows the controller of each region.
void record_changes(recording::RunWriter& writer, std::int64_t k, const RecordOptions& options,
                    const std::string& method, const std::vector<std::string>& controller_ids,
                    std::vector<std::string>& active, const std::string& source) {
  const int nv = static_cast<int>(active.size());
  for (const auto& ch : options.changes) {
    if (ch.step != k) continue;
    const int j = ch.tuning.region - 1;
    if (j < 0 || j >= nv)
      throw std::invalid_argument("RecordOptions.changes: region " + std::to_string(ch.tuning.region) +
                                  " out of range 1.." + std::to_string(nv));
    const std::string previous = active[j];
    active[j] = controller_ids[j] + "-s" + std::to_string(k);
    writer.push(config_row(ch.tuning.region, active[j], method, ch.tuning, k));
    recording::EventRow change{k, "controller_change", source, "region " + std::to_string(j + 1) + " -> " + active[j], {}};
    change.change = recording::ControllerChange{j + 1, previous, active[j], 0};
    writer.push(change);
  }
}

// The rows of one step: plant_state, membership, a local control per region, the command.
void record_step(recording::RunWriter& writer, const control::ClosedLoopResult& result, std::size_t k,
                 const control::SystemConfig& cfg, const std::vector<std::string>& active) {
  const auto& s = result.steps[k];
  recording::PlantStateRow p;
  p.step = s.step;
  p.t = s.t;
  p.x = values(s.x);
  // u_prev = the command of the previous step (the scenario's u(-1) at k = 0)
  p.u_prev = k == 0 ? values(cfg.scenario.u_prev0) : values(result.steps[k - 1].blend.u);
  p.ydes = values(s.y_des);
  p.x_true = values(s.x_true);
  p.disturbance = values(s.disturbance);
  writer.push(p);

  recording::MembershipRow m;
  m.step = s.step;
  m.theta = values(s.mem.theta);
  m.mu = values(s.mem.mu);
  m.outside = s.mem.outside();
  writer.push(m);

  for (std::size_t j = 0; j < active.size(); ++j) {
    const auto& l = s.local.at(j);
    recording::LocalControlRow r;
    r.step = s.step;
    r.region = static_cast<int>(j) + 1;
    r.controller_id = active[j];
    r.u = values(l.u);
    r.du = values(l.du);
    r.status = static_cast<int>(l.qp_status);
    r.iterations = l.iterations;
    r.solve_us = l.solve_us;
    writer.push(r);
  }

  recording::CommandRow c;
  c.step = s.step;
  c.u = values(s.blend.u);
  c.regions_mask = static_cast<std::int64_t>(s.blend.regions_mask);  // the uint64 mask's bits
  c.degraded = s.blend.degraded;
  writer.push(c);
}

}  // namespace

void record_closed_loop(const control::ClosedLoopResult& result, const control::SystemConfig& cfg,
                        recording::RunWriter& writer, const std::string& run_id,
                        const std::vector<std::string>& controller_ids, const RecordOptions& options) {
  const control::TuningSet& tuning = options.tuning ? *options.tuning : cfg.tuning;
  const auto n = static_cast<std::int64_t>(result.steps.size());
  const int nv = cfg.model->nv();
  if (static_cast<int>(controller_ids.size()) != nv || static_cast<int>(tuning.regions.size()) != nv)
    throw std::invalid_argument("record: model '" + cfg.model->name() + "' has " + std::to_string(nv) + " regions; " +
                                std::to_string(controller_ids.size()) + " controller ids and " +
                                std::to_string(tuning.regions.size()) + " tunings were given");

  recording::RunInfo info;
  info.run_id = run_id;
  info.started_at = options.started_at;
  info.mode = options.mode;
  info.scenario = cfg.scenario.name;
  info.config_json = recording::RunConfig{.system_file = cfg.source,
                                          .mode = options.mode,
                                          .steps = n,
                                          .ts = cfg.scenario.Ts,
                                          .period = 0.0,
                                          .tuning_method = tuning.method,
                                          .system_yaml = cfg.source_text,
                                          .model_name = cfg.model->name(),
                                          .model_sha256 = cfg.model->sha256(),
                                          .model_yaml = cfg.model->text()}
                         .to_json();
  writer.begin_run(info);

  const std::string source = "in-process";
  writer.push(recording::EventRow{0, "start", source, "in-process closed loop, " + std::to_string(n) + " steps"});
  for (int j = 0; j < nv; ++j)
    writer.push(config_row(j + 1, controller_ids[static_cast<std::size_t>(j)], tuning.method,
                           tuning.regions[static_cast<std::size_t>(j)], 0));

  std::vector<std::string> active = controller_ids;
  for (std::int64_t k = 0; k < n; ++k) {
    record_changes(writer, k, options, tuning.method, controller_ids, active, source);
    record_step(writer, result, static_cast<std::size_t>(k), cfg, active);
  }
  writer.push(recording::EventRow{n, "stop", source, std::to_string(n)});
  const auto st = writer.flush();
  if (st.rows_failed > 0)
    throw std::runtime_error("record_closed_loop: " + std::to_string(st.rows_failed) +
                             " rows rejected: " + writer.last_error());
  if (options.end_run) writer.end_run();
}

}  // namespace tsmpc::analysis
