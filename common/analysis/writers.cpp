// Comparison, Markdown, CSV and JSON writers.
#include <cmath>
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "analysis/analysis.hpp"
#include "recording/csv.hpp"

namespace tsmpc::analysis {

namespace {

using recording::csv_field;

std::string md_num(double v) {
  if (!std::isfinite(v)) return "n/a";
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

std::string csv_num(double v) {
  if (!std::isfinite(v)) return "";
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string md_cell(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '|' ? std::string("\\|") : std::string(1, c);
  return o;
}

nlohmann::json jnum(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::ofstream open_out(const std::filesystem::path& file) {
  std::ofstream f(file, std::ios::trunc);
  if (!f) throw std::runtime_error(file.string() + ": cannot write");
  return f;
}

void close_out(std::ofstream& f, const std::filesystem::path& file) {
  f.flush();
  if (!f) throw std::runtime_error(file.string() + ": write failed");
}

// A table column of one value per output or input: the unit in its header when the signals share
// one, else after each value.
class UnitColumn {
 public:
  explicit UnitColumn(const std::vector<Signal>& signals) : signals_(signals) {
    for (const auto& x : signals) common_ = common_ && x.unit == signals.front().unit;
  }
  std::string unit() const { return common_ && !signals_.empty() ? signals_.front().unit : ""; }
  std::string header() const { return unit().empty() ? "" : " [" + unit() + "]"; }
  std::string cell(const std::string& value, std::size_t i) const {
    return common_ || i >= signals_.size() || signals_[i].unit.empty() ? value : value + " " + signals_[i].unit;
  }

 private:
  const std::vector<Signal>& signals_;
  bool common_ = true;
};

// The unit of an index: SE is in the outputs' unit (the first report's).
std::string unit(const std::string& index, const std::vector<RunReport>& reports) {
  if (index == "RT" || index == "ST") return "s";
  if (index == "OV" || index == "SDI") return "%";
  if (index == "SE" && !reports.empty()) return UnitColumn(reports.front().series.outputs).unit();
  return "";
}

std::string channel_name(const ChannelIndexes& c) {
  return (c.output.empty() ? "-" : c.output) + "/" + (c.input.empty() ? "-" : c.input);
}

}  // namespace

bool lower_is_better(const std::string& index) { return index != "SDI"; }

bool same_value(double a, double b) {
  return std::abs(a - b) <= kTieTolerance * std::max({1.0, std::abs(a), std::abs(b)});
}

double index_value(const ChannelIndexes& c, const std::string& index) {
  if (index == "RT") return c.rt;
  if (index == "ST") return c.st;
  if (index == "OV") return c.ov;
  if (index == "SE") return c.se;
  if (index == "SDI") return c.sdi;
  if (index == "VARU") return c.varu;
  if (index == "CSE") return c.cse;
  if (index == "CEE") return c.cee;
  throw std::invalid_argument("unknown index '" + index + "'");
}

Comparison compare_runs(const std::vector<RunReport>& reports) {
  Comparison cmp;
  for (const auto& r : reports) cmp.labels.push_back(r.file.stem().string() + ":" + r.info.run_id);
  const std::size_t channels = reports.empty() ? 0 : reports[0].channels.size();
  for (std::size_t i = 0; i < channels; ++i)
    for (const char* idx : kIndexNames) {
      CompareRow row;
      row.index = idx;
      row.channel = channel_name(reports[0].channels[i]);
      bool any = false;
      double best = 0;
      for (const auto& r : reports) {
        const double v = i < r.channels.size() ? index_value(r.channels[i], idx) : std::nan("");
        row.values.push_back(v);
        if (!std::isfinite(v)) continue;
        if (!any || (lower_is_better(idx) ? v < best : v > best)) best = v;
        any = true;
      }
      bool all_tied = true;
      for (double v : row.values) {
        const bool b = any && std::isfinite(v) && same_value(v, best);
        row.best.push_back(b);
        all_tied = all_tied && b;
      }
      if (all_tied) row.best.assign(row.values.size(), false);
      if (reports.size() < 2) row.best.assign(row.values.size(), false);
      cmp.rows.push_back(std::move(row));
    }
  return cmp;
}

namespace {

// The saturation table: per input, commands on a bound and beyond the bounds.
void write_saturation(std::ostream& out, const RunReport& r) {
  std::int64_t commands = 0;
  for (const auto& t : r.completeness)
    if (t.table == "command") commands = t.rows;
  const UnitColumn in(r.series.inputs);
  out << "## Saturation\n\n"
      << "The blended command u(k) on an input bound (within " << md_num(kSaturationTolerance) << " "
      << (in.unit().empty() ? "in its input's unit" : in.unit()) << " of the configuration's u_min or u_max), over the "
      << commands << " recorded commands:\n\n"
      << "| input | u_min" << in.header() << " | u_max" << in.header()
      << " | on a bound [samples] | on a bound [%] | longest run [samples] | "
         "longest run [s] | beyond the bounds [samples] |\n"
      << "|---|---:|---:|---:|---:|---:|---:|---:|\n";
  for (std::size_t i = 0; i < r.series.inputs.size(); ++i) {
    const auto& c = r.channels[i];
    const bool bounds = r.series.u_min && r.series.u_max;
    out << "| " << c.input << " | " << (bounds ? in.cell(md_num((*r.series.u_min)[i]), i) : "n/a") << " | "
        << (bounds ? in.cell(md_num((*r.series.u_max)[i]), i) : "n/a") << " | ";
    if (c.saturation) {
      const auto& sat = *c.saturation;
      const double pct = commands > 0 ? 100.0 * static_cast<double>(sat.samples) / static_cast<double>(commands) : 0.0;
      out << sat.samples << " | " << md_num(pct) << " | " << sat.longest << " | "
          << md_num(static_cast<double>(sat.longest) * r.Ts) << " | " << sat.beyond << " |\n";
    } else {
      out << "n/a | n/a | n/a | n/a | n/a |\n";
    }
  }
}

// The plant table and the loop health: per region solve times, statuses, rho; event counts.
void write_health(std::ostream& out, const RunReport& r) {
  const UnitColumn y(r.series.outputs), d(r.series.inputs);
  out << "\n## Plant\n\n"
      << "| output | max \\|y_meas - y\\|" << y.header() << " | disturbance | max \\|d\\|" << d.header()
      << " |\n|---|---:|---|---:|\n";
  for (std::size_t i = 0; i < r.channels.size(); ++i) {
    const bool has_y = i < r.sensor_error_max.size(), has_d = i < r.disturbance_max.size();
    out << "| " << (has_y ? r.channels[i].output : "-") << " | "
        << (has_y ? y.cell(md_num(r.sensor_error_max[i]), i) : "") << " | "
        << (has_d ? "d" + std::to_string(i + 1) : "-") << " | " << (has_d ? d.cell(md_num(r.disturbance_max[i]), i) : "")
        << " |\n";
  }
  out << "\n";
  out << "## Loop health\n\n"
      << "| region | controllers | solves | median [us] | p99 [us] | max [us] | not solved | statuses | rho |\n"
      << "|---|---|---:|---:|---:|---:|---:|---|---:|\n";
  for (const auto& h : r.regions) {
    std::string ids, st;
    for (const auto& id : h.controller_ids) ids += (ids.empty() ? "" : ", ") + id;
    for (const auto& [k, v] : h.status_counts) st += (st.empty() ? "" : ", ") + k + " " + std::to_string(v);
    const bool any = h.solve_us.n > 0;
    out << "| OA" << h.region << " | " << md_cell(ids) << " | " << h.solve_us.n << " | "
        << (any ? md_num(h.solve_us.median) : "n/a") << " | " << (any ? md_num(h.solve_us.p99) : "n/a") << " | "
        << (any ? md_num(h.solve_us.max) : "n/a") << " | " << h.not_solved << " | " << st << " | "
        << md_num(h.spectral_radius) << " |\n";
  }
  out << "\n- degraded steps: " << r.degraded_steps << "\n- deadline misses: " << r.deadline_misses
      << "\n- controller changes: " << r.controller_changes << "\n- steps outside the T-S sector: " << r.outside_steps
      << "\n- events:";
  if (r.event_counts.empty()) out << " none";
  for (const auto& [k, v] : r.event_counts) out << " " << k << " " << v << ";";
}

// Completeness of the tables and the actuation check.
void write_completeness(std::ostream& out, const RunReport& r) {
  out << "\n\n## Completeness\n\n| table | rows | expected | |\n|---|---:|---:|---|\n";
  for (const auto& t : r.completeness)
    out << "| " << t.table << " | " << t.rows << " | " << t.expected << " | " << (t.ok() ? "ok" : "MISSING") << " |\n";
  const auto& a = r.actuation;
  out << "\n## Actuation\n\nThe u(k) the plant reports in plant_state(k+1) against the recorded command(k): "
      << a.checked << " steps checked, " << (a.checked - a.holds - static_cast<std::int64_t>(a.mismatches.size()))
      << " equal, " << a.holds << " documented holds (deadline_miss), " << a.mismatches.size() << " mismatches.\n";
  if (!a.mismatches.empty()) {
    out << "\n| step k | applied u(k) | recorded command(k) | |\n|---:|---|---|---|\n";
    auto vec = [](const std::vector<double>& v) {
      std::string s;
      for (const double x : v) s += (s.empty() ? "" : ", ") + md_num(x);
      return s;
    };
    for (const auto& m : a.mismatches)
      out << "| " << m.step << " | " << vec(m.applied) << " | " << (m.recorded ? vec(*m.recorded) : "none") << " | "
          << md_cell(m.why) << " |\n";
  }
  out << "\n";
}

}  // namespace

// Every reference step when the run has more than the one at t = 0 (which the indexes above are).
void write_reference_steps(std::ostream& out, const RunReport& r) {
  const auto& steps = r.reference_steps;
  if (steps.empty() || (steps.size() <= r.series.outputs.size() &&
                        std::all_of(steps.begin(), steps.end(), [](const ReferenceStep& s) { return s.k == 0; })))
    return;
  const UnitColumn y(r.series.outputs);
  out << "## Reference steps\n\n"
      << "Each output's steps, measured from the step to the sample before the next step of any output; "
         "interaction: the largest |y - y_des| of the other outputs meanwhile (- when one of them steps too).\n\n"
      << "| t [s] | output | from | to | RT [s] | ST [s] | OV [%] | SE at its end" << y.header()
      << " | interaction" << y.header() << " | note |\n|---:|---|---:|---:|---:|---:|---:|---:|---:|---|\n";
  for (const auto& s : steps)
    out << "| " << md_num(s.t) << " | " << r.series.outputs[s.output].name << " | " << md_num(s.y0) << " | "
        << md_num(s.r) << " | " << md_num(s.rt) << " | " << md_num(s.st) << " | " << md_num(s.ov) << " | "
        << y.cell(md_num(s.se), s.output) << " | " << (std::isnan(s.interaction) ? "-" : md_num(s.interaction))
        << " | " << md_cell(s.note) << " |\n";
  out << "\n";
}

void write_markdown(std::ostream& out, const RunReport& r) {
  out << "# Run " << r.info.run_id << "\n\n";
  for (const auto& w : r.warnings) out << "> **WARNING:** " << w << "\n";
  if (!r.warnings.empty()) out << "\n";
  out << "- file: `" << r.file.string() << "`\n"
      << "- mode: " << r.info.mode << ", scenario: " << r.info.scenario << "\n"
      << "- started: " << r.info.started_at << ", ended: " << (r.info.ended_at ? *r.info.ended_at : "(not ended)")
      << "\n"
      << "- steps: " << r.steps << ", Ts = " << md_num(r.Ts) << " s, complete: " << (r.complete ? "yes" : "NO")
      << "\n\n";
  const UnitColumn y(r.series.outputs);
  out << "## Performance indexes\n\n"
      << "| output | input | RT [s] | ST [s] | OV [%] | SE" << y.header()
      << " | SDI [%] | VARU | CSE | CEE | note |\n"
      << "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
  for (std::size_t i = 0; i < r.channels.size(); ++i) {
    const auto& c = r.channels[i];
    out << "| " << (c.output.empty() ? "-" : c.output) << " | " << (c.input.empty() ? "-" : c.input) << " | "
        << md_num(c.rt) << " | " << md_num(c.st) << " | " << md_num(c.ov) << " | " << y.cell(md_num(c.se), i) << " | "
        << md_num(c.sdi) << " | " << md_num(c.varu) << " | " << md_num(c.cse) << " | " << md_num(c.cee) << " | "
        << md_cell(c.note) << " |\n";
  }
  out << "\nIndexes are computed on the true outputs (model " << r.model
      << "'s outputs of plant_state x_true); the controllers read the measured ones (of x).\n\n"
      << r.sdi_note << ".\n\n";
  out << "Blended-loop stability certificate (unconstrained region, `tsmpc-tune certify` for the decay rate): "
      << r.certificate << ".\n\n";
  write_reference_steps(out, r);
  write_saturation(out, r);
  write_health(out, r);
  write_completeness(out, r);
}

void write_markdown(std::ostream& out, const Comparison& cmp, const std::vector<RunReport>& reports) {
  out << "# Comparison of " << cmp.labels.size() << " runs\n\n";
  for (const auto& r : reports)
    for (const auto& w : r.warnings) out << "> **WARNING:** " << r.file.string() << ": " << w << "\n\n";
  out << "`*` marks the better value per row: lower is better for RT, ST, OV, SE, VARU, CSE, CEE; "
         "higher is better for SDI. Values within 1e-9 (relative to max(1, |value|)) count as equal: ties "
         "are all marked, and nothing is marked when every run is equal or undefined.\n\n";
  out << "| channel | index |";
  for (const auto& l : cmp.labels) out << " " << md_cell(l) << " |";
  out << "\n|---|---|";
  for (std::size_t k = 0; k < cmp.labels.size(); ++k) out << "---:|";
  out << "\n";
  for (const auto& row : cmp.rows) {
    const std::string u = unit(row.index, reports);
    out << "| " << row.channel << " | " << row.index << (u.empty() ? "" : " [" + u + "]") << " |";
    for (std::size_t k = 0; k < row.values.size(); ++k)
      out << " " << md_num(row.values[k]) << (row.best[k] ? " *" : "") << " |";
    out << "\n";
  }
  out << "\n## Loop health\n\n| run | median solve [us] | p99 [us] | max [us] | not solved | degraded | "
         "deadline misses | controller changes | complete |\n|---|---:|---:|---:|---:|---:|---:|---:|---|\n";
  for (std::size_t k = 0; k < reports.size(); ++k) {
    const auto& r = reports[k];
    std::vector<double> all;
    std::int64_t bad = 0;
    for (std::size_t j = 0; j < r.regions.size(); ++j) {
      all.insert(all.end(), r.series.solve_us[j].begin(), r.series.solve_us[j].end());
      bad += r.regions[j].not_solved;
    }
    const bool any = !all.empty();
    const auto s = any ? metrics::summarize(all) : metrics::Summary{0, 0, 0, 0, 0};
    out << "| " << md_cell(cmp.labels[k]) << " | " << (any ? md_num(s.median) : "n/a") << " | "
        << (any ? md_num(s.p99) : "n/a") << " | " << (any ? md_num(s.max) : "n/a") << " | " << bad << " | "
        << r.degraded_steps << " | " << r.deadline_misses << " | " << r.controller_changes << " | "
        << (r.complete ? "yes" : "NO") << " |\n";
  }
  out << "\n";
}

void write_indexes_csv(const std::filesystem::path& file, const RunReport& r) {
  auto f = open_out(file);
  f << "channel,output,input,y0,r,RT,ST,OV,SE,SDI,VARU,CSE,CEE,rose,settled,sat_samples,sat_longest,sat_beyond,note\n";
  for (std::size_t i = 0; i < r.channels.size(); ++i) {
    const auto& c = r.channels[i];
    f << i + 1 << ',' << c.output << ',' << c.input << ',' << csv_num(c.y0) << ',' << csv_num(c.r) << ','
      << csv_num(c.rt) << ',' << csv_num(c.st) << ',' << csv_num(c.ov) << ',' << csv_num(c.se) << ','
      << csv_num(c.sdi) << ',' << csv_num(c.varu) << ',' << csv_num(c.cse) << ',' << csv_num(c.cee) << ','
      << int(c.rose) << ',' << int(c.settled) << ',';
    if (c.saturation)
      f << c.saturation->samples << ',' << c.saturation->longest << ',' << c.saturation->beyond << ',';
    else
      f << ",,,";
    f << csv_field(c.note) << '\n';
  }
  close_out(f, file);
}

void write_health_csv(const std::filesystem::path& file, const RunReport& r) {
  std::set<std::string> statuses;
  for (const auto& h : r.regions)
    for (const auto& [k, v] : h.status_counts) statuses.insert(k);
  auto f = open_out(file);
  f << "region,n,median_us,p99_us,max_us,mean_us,not_solved";
  for (const auto& s : statuses) f << ',' << csv_field("status_" + s);
  f << ",spectral_radius\n";
  for (const auto& h : r.regions) {
    const bool any = h.solve_us.n > 0;
    f << h.region << ',' << h.solve_us.n << ',' << (any ? csv_num(h.solve_us.median) : "") << ','
      << (any ? csv_num(h.solve_us.p99) : "") << ',' << (any ? csv_num(h.solve_us.max) : "") << ','
      << (any ? csv_num(h.solve_us.mean) : "") << ',' << h.not_solved;
    for (const auto& s : statuses) {
      const auto it = h.status_counts.find(s);
      f << ',' << (it == h.status_counts.end() ? 0 : it->second);
    }
    f << ',' << csv_num(h.spectral_radius) << '\n';
  }
  close_out(f, file);
}

void write_compare_csv(const std::filesystem::path& file, const Comparison& cmp) {
  auto f = open_out(file);
  f << "channel,index";
  for (const auto& l : cmp.labels) f << ',' << csv_field(l) << ',' << csv_field(l + "_best");
  f << '\n';
  for (const auto& row : cmp.rows) {
    f << row.channel << ',' << row.index;
    for (std::size_t k = 0; k < row.values.size(); ++k) f << ',' << csv_num(row.values[k]) << ',' << int(row.best[k]);
    f << '\n';
  }
  close_out(f, file);
}

void write_json(const std::filesystem::path& file, const RunReport& r) {
  nlohmann::json j;
  j["file"] = r.file.string();
  j["run_id"] = r.info.run_id;
  j["mode"] = r.info.mode;
  j["scenario"] = r.info.scenario;
  j["started_at"] = r.info.started_at;
  j["ended_at"] = r.info.ended_at ? nlohmann::json(*r.info.ended_at) : nlohmann::json(nullptr);
  j["recorded_complete"] = r.info.complete;
  j["complete"] = r.complete;
  j["warnings"] = r.warnings;
  j["steps"] = r.steps;
  j["Ts"] = r.Ts;
  j["sdi"] = {{"available", r.sdi_available}, {"value", jnum(r.sdi)}, {"note", r.sdi_note}};
  nlohmann::json mism = nlohmann::json::array();
  for (const auto& m : r.actuation.mismatches)
    mism.push_back({{"step", m.step}, {"applied", m.applied},
                    {"recorded", m.recorded ? nlohmann::json(*m.recorded) : nlohmann::json(nullptr)}, {"why", m.why}});
  j["actuation"] = {{"checked", r.actuation.checked}, {"holds", r.actuation.holds}, {"mismatches", mism}};
  j["certificate"] = {{"available", r.certificate_available}, {"certified", r.certified}, {"verdict", r.certificate}};
  j["reference_steps"] = nlohmann::json::array();
  for (const auto& st : r.reference_steps)
    j["reference_steps"].push_back({{"output", r.series.outputs[st.output].name}, {"step", st.k}, {"t", st.t},
                                    {"samples", st.samples}, {"y0", jnum(st.y0)}, {"r", jnum(st.r)}, {"RT", jnum(st.rt)},
                                    {"ST", jnum(st.st)}, {"OV", jnum(st.ov)}, {"SE", jnum(st.se)}, {"rose", st.rose},
                                    {"settled", st.settled}, {"interaction", jnum(st.interaction)}, {"note", st.note}});
  for (const auto& c : r.channels)
    j["channels"].push_back({{"output", c.output}, {"input", c.input}, {"y0", c.y0},   {"r", c.r},
                             {"RT", jnum(c.rt)},   {"ST", jnum(c.st)},   {"OV", jnum(c.ov)},
                             {"SE", jnum(c.se)},   {"SDI", jnum(c.sdi)}, {"VARU", jnum(c.varu)},
                             {"CSE", jnum(c.cse)}, {"CEE", jnum(c.cee)}, {"rose", c.rose},
                             {"settled", c.settled}, {"note", c.note},
                             {"saturation", c.saturation ? nlohmann::json{{"samples", c.saturation->samples},
                                                                          {"longest", c.saturation->longest},
                                                                          {"beyond", c.saturation->beyond}}
                                                         : nlohmann::json(nullptr)}});
  j["saturation_tolerance"] = kSaturationTolerance;
  j["plant"] = {{"sensor_error_max", r.sensor_error_max}, {"disturbance_max", r.disturbance_max}};
  for (const auto& h : r.regions) {
    nlohmann::json x = {{"region", h.region},
                        {"controller_ids", h.controller_ids},
                        {"status_counts", h.status_counts},
                        {"not_solved", h.not_solved},
                        {"spectral_radius", jnum(h.spectral_radius)},
                        {"sdi_controller", h.sdi_controller}};
    if (h.solve_us.n > 0)
      x["solve_us"] = {{"n", h.solve_us.n},     {"median", h.solve_us.median}, {"p99", h.solve_us.p99},
                       {"max", h.solve_us.max}, {"mean", h.solve_us.mean}};
    else
      x["solve_us"] = {{"n", 0}};
    j["regions"].push_back(x);
  }
  j["health"] = {{"degraded_steps", r.degraded_steps},
                 {"deadline_misses", r.deadline_misses},
                 {"controller_changes", r.controller_changes},
                 {"outside_steps", r.outside_steps},
                 {"events", r.event_counts}};
  for (const auto& t : r.completeness)
    j["completeness"].push_back({{"table", t.table}, {"rows", t.rows}, {"expected", t.expected}, {"ok", t.ok()}});
  auto f = open_out(file);
  f << j.dump(2) << '\n';
  close_out(f, file);
}

void write_compare_json(const std::filesystem::path& file, const Comparison& cmp) {
  nlohmann::json j;
  j["labels"] = cmp.labels;
  j["rule"] = "lower is better for RT, ST, OV, SE, VARU, CSE, CEE; higher is better for SDI";
  j["rows"] = nlohmann::json::array();
  for (const auto& row : cmp.rows) {
    nlohmann::json v = nlohmann::json::array();
    for (double x : row.values) v.push_back(jnum(x));
    j["rows"].push_back({{"channel", row.channel}, {"index", row.index}, {"values", v}, {"best", row.best}});
  }
  auto f = open_out(file);
  f << j.dump(2) << '\n';
  close_out(f, file);
}

void ensure_not_input(const std::filesystem::path& output, const std::vector<std::filesystem::path>& inputs) {
  namespace fs = std::filesystem;
  const fs::path o = fs::weakly_canonical(fs::absolute(output));
  for (const auto& in : inputs) {
    const fs::path i = fs::weakly_canonical(fs::absolute(in));
    for (const char* suffix : {"", "-wal", "-shm", "-journal"})
      if (o == fs::path(i.string() + suffix))
        throw std::invalid_argument(output.string() + " is the input database " + in.string() +
                                    (*suffix ? std::string(" (") + suffix + ")" : "") + ": refusing to write over it");
  }
}

}  // namespace tsmpc::analysis
