// analyze_run: indexes, health and completeness of one recorded run.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <span>
#include <unordered_map>

#include <fmt/format.h>

#include "analysis/analysis.hpp"
#include "control/prediction.hpp"
#include "model/model_file.hpp"
#include "qp/dense_qp.hpp"
#include "recording/run_config.hpp"
#include "tuning/certify.hpp"

namespace tsmpc::analysis {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string status_name(int status) {
  if (status >= static_cast<int>(qp::QpStatus::Solved) && status <= static_cast<int>(qp::QpStatus::NotSetUp))
    return qp::to_string(static_cast<qp::QpStatus>(status));
  return "status " + std::to_string(status);
}

// lambda_json of a controller_config row: nu*Nc values, or nu values held over Nc.
std::optional<control::RegionTuning> tuning_of(const recording::ControllerConfigRow& c, const model::Model& m,
                                               std::string& why) {
  control::RegionTuning t;
  t.region = c.region;
  t.nc = c.nc;
  t.np = c.np;
  try {
    const auto j = nlohmann::json::parse(c.lambda_json);
    const auto v = j.get<std::vector<double>>();
    Eigen::VectorXd l = Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
    if (l.size() == m.nu() && c.nc > 1) l = l.replicate(c.nc, 1).eval();
    t.lambda = l;
    control::validate(t, m.nu(), m.nv());
  } catch (const std::exception& e) {
    why = "controller " + c.controller_id + " (region " + std::to_string(c.region) + "): " + e.what();
    return std::nullopt;
  }
  return t;
}

}  // namespace

std::optional<control::SystemConfig> config_of_run(const recording::RunInfo& info, std::string* why) {
  auto fail = [&](const std::string& w) -> std::optional<control::SystemConfig> {
    if (why) *why = w;
    return std::nullopt;
  };
  std::string yaml = info.config_json, source = "run " + info.run_id + " config_json", base = ".";
  std::optional<std::string> model;  // as the run recorded it (runs before models were recorded: none)
  if (const auto rc = recording::RunConfig::from_json(info.config_json)) {
    model = rc->model_yaml;
    if (rc->system_yaml_truncated)
      return fail("the run's config_json holds no system YAML (it was truncated by the plant)");
    if (!rc->system_yaml) return fail("the run's config_json has no \"system_yaml\" text");
    yaml = *rc->system_yaml;
    const std::filesystem::path f = rc->system_file;
    if (!f.empty()) {
      source = f.string() + " (from run " + info.run_id + ")";
      if (f.has_parent_path()) base = f.parent_path().string();
    }
  }
  if (yaml.empty()) return fail("the run's config_json is empty");
  try {
    return control::parse_system_config(yaml, source, base, model);
  } catch (const std::exception& e) {
    return fail(std::string("cannot parse the run's configuration: ") + e.what());
  }
}

std::shared_ptr<const model::Model> model_of_run(const recording::RunInfo& info,
                                                 const std::optional<control::SystemConfig>& cfg) {
  if (cfg) return cfg->model;
  const auto rc = recording::RunConfig::from_json(info.config_json);
  const std::string run = "run " + info.run_id;
  try {
    if (rc && rc->model_yaml) return std::make_shared<const model::Model>(model::parse_model(*rc->model_yaml, run + " model_yaml"));
    if (!rc || rc->model_name.empty() || rc->model_name == control::kBuiltinModel)
      return std::make_shared<const model::Model>(
          model::parse_model(std::string(control::builtin_model_text()), control::kBuiltinModelSource));
  } catch (const std::exception& e) {
    throw AnalysisError(run + ": its model cannot be read: " + e.what());
  }
  throw AnalysisError(run + " flew model '" + rc->model_name +
                      "', whose text it did not record (model_yaml_truncated) and whose configuration is "
                      "unavailable: its sizes are unknown");
}

double closed_loop_spectral_radius(const control::SystemConfig& cfg, const control::RegionTuning& tuning) {
  const control::LocalMpcProblem prob = control::make_local_problem(cfg, tuning);
  const control::AugmentedModel a = control::augment(prob.model);
  const control::PredictionMatrices p = control::prediction_matrices(a, tuning.np, tuning.nc);
  return control::unconstrained_gains(a, p, tuning.lambda).spectral_radius;
}

namespace {

// The recorded tables of one run.
struct RunTables {
  std::vector<recording::PlantStateRow> ps;
  std::vector<recording::MembershipRow> mem;
  std::vector<recording::LocalControlRow> loc;
  std::vector<recording::CommandRow> cmd;
  std::vector<recording::ControllerConfigRow> ccf;
  std::vector<recording::EventRow> ev;
};

// Every array of the run has its model's size; AnalysisError naming table, column and step if not.
void check_sizes(const recording::RunReader& reader, const std::string& run_id, const RunTables& t,
                 const model::Model& m) {
  const auto check = [&](const char* table, const char* column, std::int64_t step, std::size_t n, int want) {
    if (n == static_cast<std::size_t>(want)) return;
    throw AnalysisError(reader.file().string() + ": run " + run_id + " " + table + "." + column + " at step " +
                        std::to_string(step) + ": " + std::to_string(n) + " values where its model '" + m.name() +
                        "' has " + std::to_string(want));
  };
  for (const auto& p : t.ps) {
    check("plant_state", "x", p.step, p.x.size(), m.nx());
    check("plant_state", "u_prev", p.step, p.u_prev.size(), m.nu());
    check("plant_state", "ydes", p.step, p.ydes.size(), m.ny());
    check("plant_state", "x_true", p.step, p.x_true.size(), m.nx());
    check("plant_state", "d", p.step, p.disturbance.size(), m.nu());
  }
  for (const auto& r : t.mem) {
    check("membership", "theta", r.step, r.theta.size(), m.np());
    check("membership", "mu", r.step, r.mu.size(), m.nv());
  }
  for (const auto& l : t.loc) {
    check("local_control", "u", l.step, l.u.size(), m.nu());
    check("local_control", "du", l.step, l.du.size(), m.nu());
  }
  for (const auto& c : t.cmd) check("command", "u", c.step, c.u.size(), m.nu());
}

// Run `run_id_in` (empty: the last one); AnalysisError naming the known ids when it is not there.
recording::RunInfo find_run(const recording::RunReader& reader, const std::string& run_id_in) {
  const std::string file = reader.file().string();
  const auto runs = reader.runs();
  if (runs.empty()) throw AnalysisError(file + ": no runs recorded (empty run database)");
  const std::string run_id = run_id_in.empty() ? runs.back().run_id : run_id_in;
  const auto info = reader.find_run(run_id);
  if (!info) {
    std::string ids;
    for (const auto& r : runs) ids += (ids.empty() ? "" : ", ") + r.run_id;
    throw AnalysisError(file + ": no run '" + run_id + "' (runs: " + ids + ")");
  }
  return *info;
}

// The report's vectors sized by the run's model m, over N plant_state steps.
void size_report(RunReport& rep, const model::Model& m, std::size_t N) {
  const auto ny = static_cast<std::size_t>(m.ny()), nu = static_cast<std::size_t>(m.nu()),
             nv = static_cast<std::size_t>(m.nv());
  RunSeries& s = rep.series;
  rep.model = m.name();
  for (const auto& o : m.outputs()) s.outputs.push_back({o.name, o.unit});
  for (const auto& i : m.inputs()) s.inputs.push_back({i.name, i.unit});
  s.y.resize(ny);
  s.y_meas.resize(ny);
  s.ydes.resize(ny);
  s.disturbance.resize(nu);
  s.u.assign(nu, std::vector<double>(N, kNaN));
  s.mu.assign(nv, std::vector<double>(N, kNaN));
  s.local.assign(nv, std::vector<std::vector<double>>(nu, std::vector<double>(N, kNaN)));
  s.solve_us.resize(nv);
  rep.sensor_error_max.assign(ny, 0.0);
  rep.disturbance_max.assign(nu, 0.0);
  rep.regions.resize(nv);
  for (std::size_t j = 0; j < nv; ++j) rep.regions[j].region = static_cast<int>(j) + 1;
  rep.channels.resize(std::max(ny, nu));
}

// The plant's series (true and measured outputs, disturbances, references), the commands and
// the memberships, on the plant_state steps. Returns step -> row of plant_state.
std::unordered_map<std::int64_t, std::size_t> plant_series(RunReport& rep, const RunTables& t, const model::Model& m) {
  RunSeries& s = rep.series;
  std::unordered_map<std::int64_t, std::size_t> index;
  Eigen::VectorXd y(m.ny()), y_meas(m.ny());
  const auto vec = [](const std::vector<double>& v) {
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
  };
  for (std::size_t k = 0; k < t.ps.size(); ++k) {
    const auto& p = t.ps[k];
    index[p.step] = k;
    s.step.push_back(p.step);
    s.t.push_back(p.t);
    m.output_values(vec(p.x_true), y);
    m.output_values(vec(p.x), y_meas);
    for (std::size_t i = 0; i < s.y.size(); ++i) {
      const auto e = static_cast<Eigen::Index>(i);
      s.y[i].push_back(y[e]);
      s.y_meas[i].push_back(y_meas[e]);
      s.ydes[i].push_back(p.ydes[i]);
      rep.sensor_error_max[i] = std::max(rep.sensor_error_max[i], std::abs(y_meas[e] - y[e]));
    }
    for (std::size_t i = 0; i < s.disturbance.size(); ++i) {
      s.disturbance[i].push_back(p.disturbance[i]);
      rep.disturbance_max[i] = std::max(rep.disturbance_max[i], std::abs(p.disturbance[i]));
    }
  }
  for (const auto& c : t.cmd)
    if (auto it = index.find(c.step); it != index.end())
      for (std::size_t i = 0; i < s.u.size(); ++i) s.u[i][it->second] = c.u[i];
  for (const auto& r : t.mem) {
    if (r.outside) ++rep.outside_steps;
    if (auto it = index.find(r.step); it != index.end())
      for (std::size_t j = 0; j < s.mu.size(); ++j) s.mu[j][it->second] = r.mu[j];
  }
  return index;
}

// The local controls: per region its series, solve times and QP statuses. Returns the
// controller that answered the latest step of each region ("" if none).
std::vector<std::string> local_series(RunReport& rep, const RunTables& t,
                                      const std::unordered_map<std::int64_t, std::size_t>& index) {
  RunSeries& s = rep.series;
  const int nv = static_cast<int>(rep.regions.size());
  std::vector<std::string> last_controller(rep.regions.size());
  std::vector<std::int64_t> last_controller_step(rep.regions.size(), -1);
  for (const auto& l : t.loc) {
    if (l.region < 1 || l.region > nv) continue;
    const auto j = static_cast<std::size_t>(l.region - 1);
    auto& h = rep.regions[j];
    s.solve_us[j].push_back(l.solve_us);
    ++h.status_counts[status_name(l.status)];
    if (l.status != static_cast<int>(qp::QpStatus::Solved)) ++h.not_solved;
    if (std::find(h.controller_ids.begin(), h.controller_ids.end(), l.controller_id) == h.controller_ids.end())
      h.controller_ids.push_back(l.controller_id);
    if (l.step >= last_controller_step[j]) {
      last_controller_step[j] = l.step;
      last_controller[j] = l.controller_id;
    }
    if (auto it = index.find(l.step); it != index.end())
      for (std::size_t i = 0; i < s.local[j].size(); ++i) s.local[j][i][it->second] = l.u[i];
  }
  for (std::size_t j = 0; j < rep.regions.size(); ++j)
    if (!s.solve_us[j].empty()) rep.regions[j].solve_us = metrics::summarize(s.solve_us[j]);
  return last_controller;
}

std::int64_t event_count(const RunReport& rep, const char* kind) {
  const auto it = rep.event_counts.find(kind);
  return it == rep.event_counts.end() ? std::int64_t{0} : it->second;
}

// The controller_config row of region j+1 SDI is computed from: the controller that answered
// last; else the strongest, latest row; nullptr when the region has none.
const recording::ControllerConfigRow* sdi_row(const std::vector<recording::ControllerConfigRow>& ccf, int j,
                                              const std::string& last_controller) {
  const recording::ControllerConfigRow* pick = nullptr;
  for (const auto& c : ccf)
    if (c.region == j + 1 && c.controller_id == last_controller) pick = &c;
  if (!pick)
    for (const auto& c : ccf)
      if (c.region == j + 1 && (!pick || c.strength > pick->strength ||
                                (c.strength == pick->strength && c.received_step >= pick->received_step)))
        pick = &c;
  return pick;
}

// The blended loop's certificate at decay rate 1 (no bisection) for the tunings SDI used.
void certify_run(RunReport& rep, const control::SystemConfig& cfg, const control::TuningSet& used) {
  try {
    tuning::CertifySettings cs;
    cs.bisect = false;
    cs.stop_at_first = true;
    cs.counterexample_first = true;
    const tuning::CertifyResult c = tuning::certify(tuning::blended_loop(cfg, used), cs);
    rep.certificate_available = true;
    rep.certified = c.certified;
    rep.certificate = c.verdict;
  } catch (const std::exception& e) {
    rep.certificate = std::string("certificate unavailable: ") + e.what();
  }
}

// SDI from the config's vertex models and the controller_config rows, and the certificate of the
// same tunings; each region's spectral radius (NaN where unknown).
void stability(RunReport& rep, const control::SystemConfig& cfg, const RunTables& t,
               const std::vector<std::string>& last_controller) {
  const int nv = cfg.model->nv();
  std::vector<double> rho(static_cast<std::size_t>(nv), kNaN);
  std::string why;
  bool ok = true;
  std::vector<std::string> from_config;
  control::TuningSet used;  // what SDI is computed from, for the certificate
  used.regions.resize(static_cast<std::size_t>(nv));
  for (int j = 0; j < nv && ok; ++j) {
    std::optional<control::RegionTuning> tuning;
    if (const auto* pick = sdi_row(t.ccf, j, last_controller[static_cast<std::size_t>(j)])) {
      tuning = tuning_of(*pick, *cfg.model, why);
      rep.regions[j].sdi_controller = pick->controller_id;
    } else {
      tuning = cfg.tuning.regions[j];
      rep.regions[j].sdi_controller = "(config tuning)";
      from_config.push_back(std::to_string(j + 1));
    }
    if (!tuning) {
      ok = false;
      break;
    }
    used.regions[j] = *tuning;
    try {
      rho[j] = closed_loop_spectral_radius(cfg, *tuning);
    } catch (const std::exception& e) {
      why = "region " + std::to_string(j + 1) + ": " + e.what();
      ok = false;
    }
  }
  for (std::size_t j = 0; j < rho.size(); ++j) rep.regions[j].spectral_radius = rho[j];
  if (!ok) {
    rep.sdi_note = "SDI unavailable: " + why;
    rep.certificate = "certificate unavailable: " + why;
    return;
  }
  rep.sdi_available = true;
  rep.sdi = metrics::stability_degree_index(rho);
  rep.sdi_note = "SDI = 100 (1 - max_j rho(A_j - B_j K_mpc,j)) from the run's configuration and controller_config rows";
  if (!from_config.empty()) {
    std::string r;
    for (const auto& x : from_config) r += (r.empty() ? "" : ",") + x;
    rep.sdi_note += "; regions " + r + " have no controller_config row: the configuration's tuning was used";
  }
  certify_run(rep, cfg, used);
}

void add_note(ChannelIndexes& c, const std::string& note) { c.note += std::string(c.note.empty() ? "" : "; ") + note; }

// The samples at which output i's reference steps: 0 when it differs from the output there, and
// every change after.
std::vector<std::int64_t> step_samples(const RunSeries& s, std::size_t i) {
  std::vector<std::int64_t> out;
  const auto& r = s.ydes[i];
  for (std::size_t k = 0; k < r.size(); ++k)
    if (k == 0 ? r[0] != s.y[i][0] : r[k] != r[k - 1]) out.push_back(static_cast<std::int64_t>(k));
  return out;
}

// Every output's reference steps, each measured on its segment: from the step to the sample
// before the next step of any output (whose response would otherwise count as this one's).
std::vector<ReferenceStep> reference_steps(const RunSeries& s, double Ts) {
  std::vector<ReferenceStep> out;
  const std::size_t ny = s.outputs.size();
  std::vector<std::vector<std::int64_t>> at(ny);
  for (std::size_t i = 0; i < ny; ++i) at[i] = step_samples(s, i);
  for (std::size_t i = 0; i < ny; ++i)
    for (std::size_t n = 0; n < at[i].size(); ++n) {
      ReferenceStep st;
      st.output = i;
      st.k = at[i][n];
      const auto kk = static_cast<std::size_t>(st.k);
      std::size_t end = s.y[i].size();  // the next step of any output ends the segment
      for (const auto& other : at)
        for (const auto k : other)
          if (k > st.k) end = std::min(end, static_cast<std::size_t>(k));
      st.t = s.t[kk];
      st.samples = static_cast<std::int64_t>(end - kk);
      st.y0 = s.y[i][kk];
      st.r = s.ydes[i][kk];
      st.se = std::abs(st.r - s.y[i][end - 1]);
      try {
        const auto m = metrics::step_indexes(std::span<const double>(s.y[i]).subspan(kk, end - kk), Ts, st.y0, st.r);
        st.rt = m.rise_time, st.st = m.settling_time, st.ov = m.overshoot_pct;
        st.rose = m.rose, st.settled = m.settled;
        if (!m.rose) st.note = "never reaches 90 % of the step";
        else if (!m.settled) st.note = "not settled before the next reference step";
      } catch (const std::exception& e) {
        st.rt = st.st = st.ov = kNaN;
        st.note = std::string("step indexes undefined: ") + e.what();
      }
      bool alone = true;
      for (std::size_t j = 0; j < ny; ++j)
        if (j != i && std::find(at[j].begin(), at[j].end(), st.k) != at[j].end()) alone = false;
      st.interaction = alone ? 0.0 : kNaN;
      for (std::size_t j = 0; alone && j < ny; ++j)
        for (std::size_t k = kk; j != i && k < end; ++k)
          st.interaction = std::max(st.interaction, std::abs(s.y[j][k] - s.ydes[j][k]));
      out.push_back(st);
    }
  std::stable_sort(out.begin(), out.end(), [](const ReferenceStep& a, const ReferenceStep& b) { return a.k < b.k; });
  return out;
}

// Output i's step indexes: those of its first reference step, on that step's segment (the whole
// record for a single step at t = 0); SE at the record's end against the last reference.
void output_indexes(const RunReport& rep, ChannelIndexes& c, std::size_t i) {
  const RunSeries& s = rep.series;
  c.output = s.outputs[i].name;
  c.y0 = s.y[i].front();
  c.r = s.ydes[i].back();
  const auto first = std::find_if(rep.reference_steps.begin(), rep.reference_steps.end(),
                                  [&](const ReferenceStep& st) { return st.output == i; });
  if (first != rep.reference_steps.end() && (first->k != 0 || first->samples != static_cast<std::int64_t>(s.y[i].size()))) {
    c.y0 = first->y0;
    c.rt = first->rt, c.st = first->st, c.ov = first->ov;
    c.rose = first->rose, c.settled = first->settled;
    c.se = std::abs(c.r - s.y[i].back());
    const auto n = std::count_if(rep.reference_steps.begin(), rep.reference_steps.end(),
                                 [&](const ReferenceStep& st) { return st.output == i; });
    c.note = fmt::format("RT, ST, OV of the first of {} reference steps (t = {:g} s, to {:g})", n, first->t, first->r);
    if (!first->note.empty()) c.note += ": " + first->note;
    return;
  }
  try {
    const auto st = metrics::step_indexes(s.y[i], rep.Ts, c.y0, c.r);
    c.rt = st.rise_time;
    c.st = st.settling_time;
    c.ov = st.overshoot_pct;
    c.se = st.static_error;
    c.rose = st.rose;
    c.settled = st.settled;
    if (!st.rose) c.note = "never reaches 90 % of the step";
    else if (!st.settled) c.note = "not settled within the record";
  } catch (const std::exception& e) {
    c.rt = c.st = c.ov = kNaN;
    c.se = std::abs(c.r - s.y[i].back());
    c.note = std::string("step indexes undefined: ") + e.what();
  }
}

// Input i's control indexes and saturation.
void input_indexes(const RunReport& rep, ChannelIndexes& c, std::size_t i, const RunTables& t,
                   const std::string& cfg_why) {
  const RunSeries& s = rep.series;
  c.input = "u" + std::to_string(i + 1);
  std::vector<double> u;
  for (const auto& r : t.cmd) u.push_back(r.u[i]);
  if (u.empty()) {
    c.varu = c.cse = c.cee = kNaN;
    add_note(c, "no command rows");
    return;
  }
  try {
    const auto ci = metrics::control_indexes(u, rep.Ts, t.ps.front().u_prev[i]);
    c.varu = ci.varu;
    c.cse = ci.cse;
    c.cee = ci.cee;
  } catch (const std::exception& e) {
    c.varu = c.cse = c.cee = kNaN;
    add_note(c, std::string("control indexes undefined: ") + e.what());
  }
  if (!s.u_min || !s.u_max) {
    add_note(c, "saturation unknown: no input bounds (" + cfg_why + ")");
    return;
  }
  try {
    c.saturation = metrics::saturation(u, (*s.u_min)[i], (*s.u_max)[i], kSaturationTolerance);
  } catch (const std::exception& e) {
    add_note(c, std::string("saturation unknown: ") + e.what());
  }
}

// Channel i: output i's step indexes and input i's control indexes, NaN for a side the model
// has not (more outputs than inputs, or the other way).
void channel_indexes(RunReport& rep, std::size_t i, const RunTables& t, const std::string& cfg_why) {
  const RunSeries& s = rep.series;
  ChannelIndexes& c = rep.channels[i];
  c.sdi = rep.sdi;
  if (i < s.outputs.size()) {
    output_indexes(rep, c, i);
  } else {
    c.y0 = c.r = c.rt = c.st = c.ov = c.se = kNaN;
    c.note = "no output " + std::to_string(i + 1) + " (the model has " + std::to_string(s.outputs.size()) + ")";
  }
  if (i < s.inputs.size()) {
    input_indexes(rep, c, i, t, cfg_why);
  } else {
    c.varu = c.cse = c.cee = kNaN;
    add_note(c, "no input u" + std::to_string(i + 1) + " (the model has " + std::to_string(s.inputs.size()) + ")");
  }
}

// Row counts against what the plant_state steps imply, and the run's warnings.
void completeness(RunReport& rep, const recording::RunReader& reader, const RunTables& t,
                  std::optional<std::int64_t> planned_steps) {
  const std::string& run_id = rep.info.run_id;
  const std::int64_t n = rep.steps;
  const auto nv = static_cast<std::int64_t>(rep.regions.size());
  const std::int64_t starts = event_count(rep, "start"), stops = event_count(rep, "stop");
  rep.completeness = {
      {"plant_state", n, planned_steps ? *planned_steps : n},
      {"membership", static_cast<std::int64_t>(t.mem.size()), n},
      {"local_control", static_cast<std::int64_t>(t.loc.size()), n * nv},
      {"command", static_cast<std::int64_t>(t.cmd.size()), n},
      {"controller_config", static_cast<std::int64_t>(t.ccf.size()), nv},
      {"events(start+stop)", (starts > 0 ? 1 : 0) + (stops > 0 ? 1 : 0), 2},
  };
  rep.complete = rep.info.complete;
  if (!rep.info.complete) rep.warnings.push_back(recording::incomplete_run_warning(run_id));
  for (const auto& c : rep.completeness)
    if (!c.ok()) {
      rep.complete = false;
      rep.warnings.push_back("table " + c.table + " of run " + run_id + " has " + std::to_string(c.rows) +
                             " rows, expected " + std::to_string(c.expected));
    }
  if (!rep.sdi_available) rep.warnings.push_back(rep.sdi_note);
  rep.actuation = check_actuation(reader, run_id);
  if (!rep.actuation.ok())
    rep.warnings.push_back(std::to_string(rep.actuation.mismatches.size()) + " of " +
                           std::to_string(rep.actuation.checked) +
                           " steps: the input the plant applied is not the recorded command (section Actuation)");
  const RunSeries& s = rep.series;
  for (std::size_t i = 0; i < rep.channels.size(); ++i) {
    const auto& c = rep.channels[i];
    if (!c.saturation || c.saturation->beyond == 0) continue;  // only an input has one
    char bounds[64];
    std::snprintf(bounds, sizeof bounds, "[%.6g, %.6g]", (*s.u_min)[i], (*s.u_max)[i]);
    rep.warnings.push_back(c.input + ": " + std::to_string(c.saturation->beyond) +
                           " commands beyond the configuration's input bounds " + bounds + " (section Saturation)");
  }
}

}  // namespace

RunReport analyze_run(const recording::RunReader& reader, const std::string& run_id_in) {
  RunReport rep;
  rep.file = reader.file();
  rep.info = find_run(reader, run_id_in);
  const std::string& run_id = rep.info.run_id;
  RunTables t;
  t.ps = reader.plant_state(run_id);
  if (t.ps.empty())
    throw AnalysisError(reader.file().string() + ": run " + run_id + " has no plant_state rows: nothing to analyse");
  t.mem = reader.membership(run_id);
  t.loc = reader.local_control(run_id);
  t.cmd = reader.commands(run_id);
  t.ccf = reader.controller_configs(run_id);
  t.ev = reader.events(run_id);
  const auto n = static_cast<std::int64_t>(t.ps.size());
  rep.steps = n;

  // Configuration: the model, Ts, the input bounds and SDI.
  std::string cfg_why;
  const auto cfg = config_of_run(rep.info, &cfg_why);
  const auto model = model_of_run(rep.info, cfg);
  check_sizes(reader, run_id, t, *model);
  size_report(rep, *model, t.ps.size());
  const auto rc = recording::RunConfig::from_json(rep.info.config_json);
  std::optional<std::int64_t> planned_steps;
  if (rc) planned_steps = rc->steps;
  if (cfg)
    rep.Ts = cfg->scenario.Ts;
  else if (rc && rc->ts)
    rep.Ts = *rc->ts;
  if (!(rep.Ts > 0) && n >= 2) rep.Ts = (t.ps.back().t - t.ps.front().t) / static_cast<double>(n - 1);

  const auto index = plant_series(rep, t, *model);
  const auto last_controller = local_series(rep, t, index);
  if (cfg) {
    rep.series.u_min = std::vector<double>(cfg->bounds.u_min.begin(), cfg->bounds.u_min.end());
    rep.series.u_max = std::vector<double>(cfg->bounds.u_max.begin(), cfg->bounds.u_max.end());
  }

  // Health.
  for (const auto& c : t.cmd)
    if (c.degraded) ++rep.degraded_steps;
  for (const auto& e : t.ev) ++rep.event_counts[e.kind];
  rep.deadline_misses = event_count(rep, "deadline_miss");
  rep.controller_changes = event_count(rep, "controller_change");

  if (cfg) {
    stability(rep, *cfg, t, last_controller);
  } else {
    for (auto& r : rep.regions) r.spectral_radius = kNaN;
    rep.sdi_note = "SDI unavailable: " + cfg_why;
    rep.certificate = "certificate unavailable: " + cfg_why;
  }
  if (!rep.sdi_available) rep.sdi = kNaN;
  rep.reference_steps = reference_steps(rep.series, rep.Ts);
  for (std::size_t i = 0; i < rep.channels.size(); ++i) channel_indexes(rep, i, t, cfg_why);
  completeness(rep, reader, t, planned_steps);
  return rep;
}

}  // namespace tsmpc::analysis
