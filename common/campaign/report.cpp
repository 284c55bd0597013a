// Statistics, survived mismatch, the verdict and the writers of a campaign report (report.hpp).
#include "campaign/report.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "analysis/analysis.hpp"
#include "control/config.hpp"
#include "metrics/indexes.hpp"

namespace tsmpc::campaign {

namespace fs = std::filesystem;

namespace {


std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
std::string num(double v) { return std::isfinite(v) ? fmt("%.4g", v) : std::string("n/a"); }
std::string pct(double rate) { return std::isfinite(rate) ? fmt("%.3g", 100 * rate) + " %" : std::string("n/a"); }
std::string csv_num(double v) { return std::isfinite(v) ? fmt("%.17g", v) : std::string(); }
nlohmann::json json_num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

/// "k of n (rate %, 95 % interval lo-hi %)".
std::string proportion_text(const Proportion& p) {
  return std::to_string(p.k) + " of " + std::to_string(p.n) + (p.n == 1 ? " run (" : " runs (") + pct(p.rate) + ", 95 % Wilson interval " +
         fmt("%.3g", 100 * p.lo) + "-" + fmt("%.3g", 100 * p.hi) + " %)";
}

// "0.5 rad", or "0.5" for a dimensionless value.
std::string with_unit(const std::string& value, const std::string& unit) { return unit.empty() ? value : value + " " + unit; }

std::string join(const std::vector<std::string>& v, const std::string& last_sep = " and ") {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) s += i + 1 == v.size() ? last_sep : ", ";
    s += "**" + v[i] + "**";
  }
  return s;
}


void write_file(const fs::path& file, const std::string& text) {
  if (file.has_parent_path()) fs::create_directories(file.parent_path());
  std::ofstream f(file, std::ios::trunc);
  f << text;
  if (!f.flush()) throw std::runtime_error(file.string() + ": cannot write");
}

double nominal_sdi(const CampaignInfo& info, const std::string& tuning, std::string* why) {
  const auto base = info.meta.find("base_text");
  const auto t = info.tunings_yaml.find(tuning);
  if (base == info.meta.end() || base->second.empty()) {
    *why = "the campaign database holds no base scenario text";
    return kNaN;
  }
  if (t == info.tunings_yaml.end() || t->second.empty()) {
    *why = "no resolved tuning stored for '" + tuning + "'";
    return kNaN;
  }
  try {
    const auto src = info.meta.count("base_scenario") ? info.meta.at("base_scenario") : std::string("base scenario");
    const fs::path dir = fs::path(src).has_parent_path() ? fs::path(src).parent_path() : fs::path(".");
    // The model file as the campaign ran it, when recorded: the base's model: path may have moved.
    std::optional<std::string> model_text;
    if (const auto m = info.meta.find("model_text"); m != info.meta.end() && !m->second.empty()) model_text = m->second;
    const control::SystemConfig cfg = control::parse_system_config(base->second, src, dir.string(), model_text);
    const control::TuningSet ts = control::parse_tuning(YAML::Load(t->second), "tunings." + tuning, *cfg.model);
    std::vector<double> rho;
    for (const auto& r : ts.regions) rho.push_back(analysis::closed_loop_spectral_radius(cfg, r));
    return metrics::stability_degree_index(rho);
  } catch (const std::exception& e) {
    *why = e.what();
    return kNaN;
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Statistics.

Proportion wilson(std::size_t k, std::size_t n, double z) {
  if (k > n) throw std::invalid_argument("wilson: k = " + std::to_string(k) + " > n = " + std::to_string(n));
  Proportion p;
  p.k = k;
  p.n = n;
  if (n == 0) {
    p.rate = kNaN;
    p.lo = 0;
    p.hi = 1;
    return p;
  }
  const double nn = static_cast<double>(n), ph = static_cast<double>(k) / nn, z2 = z * z;
  const double denom = 1 + z2 / nn;
  const double centre = (ph + z2 / (2 * nn)) / denom;
  const double half = z / denom * std::sqrt(ph * (1 - ph) / nn + z2 / (4 * nn * nn));
  p.rate = ph;
  // At k = 0 (k = n) the bound is 0 (1) in exact arithmetic; rounding must not move it.
  p.lo = k == 0 ? 0.0 : std::max(0.0, centre - half);
  p.hi = k == n ? 1.0 : std::min(1.0, centre + half);
  return p;
}

bool separated_below(const Proportion& a, const Proportion& b) { return a.n > 0 && b.n > 0 && a.hi < b.lo; }

Quantiles quantiles(std::vector<double> v) {
  Quantiles q;
  q.n = v.size();
  if (v.empty()) {
    q.median = q.p95 = q.min = q.max = kNaN;
    return q;
  }
  for (double x : v)
    if (!std::isfinite(x)) throw std::invalid_argument("quantiles: a value is not finite");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  q.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  const std::size_t rank = (95 * n + 99) / 100;  // ceil(0.95 n) in integers
  q.p95 = v[std::max<std::size_t>(rank, 1) - 1];
  q.min = v.front();
  q.max = v.back();
  return q;
}

std::string IndexId::name() const { return channel < 0 ? index : index + "." + channel_name; }

bool output_index(const std::string& index) { return index == "RT" || index == "ST" || index == "OV" || index == "SE"; }

const std::vector<Channel>& channels_of(const std::string& index, const CampaignModel& m) {
  return output_index(index) ? m.outputs : m.inputs;
}

namespace {
// "u" as a factor of a product: "(N m)" when it has a space, nothing when dimensionless.
std::string squared(const std::string& u) {
  if (u.empty()) return "";
  return (u.find(' ') == std::string::npos ? u : "(" + u + ")") + "²";
}
}  // namespace

std::string unit_of(const IndexId& id, const CampaignModel& m) {
  if (id.index == "RT" || id.index == "ST") return "s";
  if (id.index == "OV") return "%";
  if (id.index == kMaxAbsError) {
    for (const auto& o : m.outputs)
      if (o.unit != m.outputs.front().unit) return "";
    return m.outputs.empty() ? "" : m.outputs.front().unit;
  }
  const auto& ch = channels_of(id.index, m).at(static_cast<std::size_t>(id.channel));
  if (id.index == "SE") return ch.unit;
  if (id.index == "VARU") return squared(ch.unit);
  return ch.unit.empty() ? "s" : squared(ch.unit) + " s";
}

IndexId index_id(const std::string& index, int channel, const CampaignModel& m) {
  if (index == kMaxAbsError) return {kMaxAbsError, -1, "", unit_of({kMaxAbsError, -1, "", ""}, m)};
  if (std::find(kRunIndexes.begin(), kRunIndexes.end(), index) == kRunIndexes.end())
    throw std::invalid_argument("unknown index " + index);
  const auto& chs = channels_of(index, m);
  if (channel < 0 || channel >= static_cast<int>(chs.size()))
    throw std::invalid_argument(index + " of channel " + std::to_string(channel + 1) + ": " + m.describe() + " has " +
                                std::to_string(chs.size()) + (output_index(index) ? " outputs" : " inputs"));
  IndexId id{index, channel, chs[static_cast<std::size_t>(channel)].name, ""};
  id.unit = unit_of(id, m);
  return id;
}

IndexId parse_index_id(const std::string& text, const CampaignModel& m) {
  if (text == kMaxAbsError) return index_id(kMaxAbsError, -1, m);
  auto names = [](const std::vector<Channel>& c) {
    std::string s;
    for (const auto& x : c) s += (s.empty() ? "" : " ") + x.name;
    return s;
  };
  const auto dot = text.find('.');
  if (dot != std::string::npos) {
    const std::string idx = text.substr(0, dot), ch = text.substr(dot + 1);
    if (std::find(kRunIndexes.begin(), kRunIndexes.end(), idx) != kRunIndexes.end()) {
      const auto& chs = channels_of(idx, m);
      for (std::size_t c = 0; c < chs.size(); ++c)
        if (chs[c].name == ch) return index_id(idx, static_cast<int>(c), m);
      throw std::invalid_argument("'" + text + "': " + idx + " is per " + (output_index(idx) ? "output" : "input") +
                                  ", and the " + (output_index(idx) ? "outputs" : "inputs") + " of model '" + m.name +
                                  "' are " + names(chs));
    }
  }
  throw std::invalid_argument("'" + text + "' is not an index: expected max_abs_error or INDEX.CHANNEL with INDEX "
                              "one of RT ST OV SE (CHANNEL an output: " + names(m.outputs) + ") or VARU CSE CEE "
                              "(CHANNEL an input: " + names(m.inputs) + ")");
}

std::vector<IndexId> all_index_ids(const CampaignModel& m) {
  std::vector<IndexId> ids;
  for (const auto& i : kRunIndexes)
    for (std::size_t c = 0; c < channels_of(i, m).size(); ++c) ids.push_back(index_id(i, static_cast<int>(c), m));
  ids.push_back(index_id(kMaxAbsError, -1, m));
  return ids;
}

double index_of(const RunRow& r, const IndexId& id) {
  if (id.channel < 0) return r.max_abs_error;
  const auto c = static_cast<std::size_t>(id.channel);
  if (output_index(id.index)) {
    const OutputIndexes& o = r.outputs.at(c);
    return id.index == "RT" ? o.rt : id.index == "ST" ? o.st : id.index == "OV" ? o.ov : o.se;
  }
  const InputIndexes& i = r.inputs.at(c);
  if (id.index == "VARU") return i.varu;
  if (id.index == "CSE") return i.cse;
  if (id.index == "CEE") return i.cee;
  throw std::invalid_argument("unknown index " + id.index);
}

bool lower_is_better(const IndexId& id) { return id.channel < 0 || analysis::lower_is_better(id.index); }

bool failed(const RunRow& r) { return r.failed || r.diverged || r.status != "ok"; }

MismatchSurvival mismatch_survival(const std::vector<RunRow>& runs, const std::string& factor) {
  MismatchSurvival m;
  m.factor = factor;
  m.max_tested = kNaN;
  m.survived = kNaN;
  m.first_failure = kNaN;
  std::vector<std::pair<double, bool>> dev;  // |scale - 1|, failed
  for (const auto& r : runs) {
    const auto it = r.factors.find(factor);
    if (it == r.factors.end()) continue;
    if (!std::isfinite(it->second))
      throw std::invalid_argument("run " + r.run_key + ": factor " + factor + " is not finite");
    dev.emplace_back(std::abs(it->second - 1.0), failed(r));
  }
  m.runs = dev.size();
  if (dev.empty()) return m;
  for (const auto& [d, f] : dev) {
    m.max_tested = std::isnan(m.max_tested) ? d : std::max(m.max_tested, d);
    if (f) m.first_failure = std::isnan(m.first_failure) ? d : std::min(m.first_failure, d);
  }
  if (std::isnan(m.first_failure)) {
    m.all_survived = true;
    m.survived = m.max_tested;
    return m;
  }
  // A grid level computed as lo + step*l lands a few ulps off (|0.8 - 1| > |1.2 - 1|): deviations
  // equal within analysis::same_value count as the same level.
  for (const auto& [d, f] : dev)
    if (d < m.first_failure && !analysis::same_value(d, m.first_failure)) m.survived = std::isnan(m.survived) ? d : std::max(m.survived, d);
  return m;
}

const IndexStats* TuningStats::find(const IndexId& id) const {
  for (const auto& s : indexes)
    if (s.id.index == id.index && s.id.channel == id.channel) return &s;
  return nullptr;
}

std::optional<std::size_t> worst_run(const std::vector<RunRow>& runs, const IndexId& primary) {
  if (runs.empty()) return std::nullopt;
  auto severity = [](const RunRow& r) { return r.status != "ok" || r.diverged ? 2 : (failed(r) ? 1 : 0); };
  const bool low = lower_is_better(primary);
  // Larger key = worse: severity, then whether the value is defined, then the value's badness.
  auto worse = [&](const RunRow& a, const RunRow& b) {
    if (severity(a) != severity(b)) return severity(a) > severity(b);
    const double va = index_of(a, primary), vb = index_of(b, primary);
    const bool fa = std::isfinite(va), fb = std::isfinite(vb);
    if (fa != fb) return fa;
    if (fa && va != vb) return low ? va > vb : va < vb;
    return a.run_key < b.run_key;
  };
  std::size_t w = 0;
  for (std::size_t i = 1; i < runs.size(); ++i)
    if (worse(runs[i], runs[w])) w = i;
  return w;
}

TuningStats tuning_stats(const std::string& name, const std::vector<RunRow>& runs,
                         const std::vector<std::string>& mismatch_factors, const IndexId& primary,
                         const CampaignModel& m) {
  TuningStats t;
  t.name = name;
  t.runs = runs.size();
  t.nominal_sdi = kNaN;
  std::size_t div = 0, out = 0, sat = 0, uns = 0, err = 0, fail = 0;
  std::vector<const RunRow*> ok;
  for (const auto& r : runs) {
    div += r.diverged || r.status == "diverged";
    out += r.outside;
    sat += r.saturated;
    uns += r.not_settled;
    err += r.status == "error";
    fail += failed(r);
    if (r.status == "ok" && !r.diverged) ok.push_back(&r);
  }
  const std::size_t n = runs.size();
  t.failures = {wilson(div, n), wilson(out, n), wilson(sat, n), wilson(uns, n), wilson(err, n), wilson(fail, n)};
  t.analysed = ok.size();
  for (const auto& id : all_index_ids(m)) {
    IndexStats s;
    s.id = id;
    std::vector<double> v;
    for (const RunRow* r : ok) {
      const double x = index_of(*r, id);
      if (std::isfinite(x))
        v.push_back(x);
      else
        ++s.undefined;
    }
    s.q = quantiles(std::move(v));
    s.worst = lower_is_better(id) ? s.q.max : s.q.min;
    t.indexes.push_back(s);
  }
  for (const auto& f : mismatch_factors) t.mismatch.push_back(mismatch_survival(runs, f));
  if (const auto w = worst_run(runs, primary)) t.worst_run = runs[*w].run_key;
  return t;
}

// ---------------------------------------------------------------------------------------------
// The verdict.

namespace {

// "a 1/10 (...), b 2/10 (...) and c ...": the tunings with their failure proportions.
std::string failure_list(const std::vector<const TuningStats*>& ts) {
  std::string o;
  for (std::size_t i = 0; i < ts.size(); ++i)
    o += (i ? (i + 1 == ts.size() ? " and " : ", ") : "") + ts[i]->name + " " + proportion_text(ts[i]->failures.failed);
  return o;
}

// Among tunings whose failure rates do not separate: the best median of the primary index
// (winners, basis and the rest of the text).
void decide_by_median(const std::vector<const TuningStats*>& overlap, const IndexId& primary, Verdict& v,
                      std::ostringstream& s) {
  double m_best = kNaN;
  std::vector<std::pair<const TuningStats*, double>> med;
  for (const auto* t : overlap) {
    const IndexStats* st = t->find(primary);
    const double m = st ? st->q.median : kNaN;
    med.emplace_back(t, m);
    const bool better = std::isnan(m_best) || (lower_is_better(primary) ? m < m_best : m > m_best);
    if (std::isfinite(m) && better) m_best = m;
  }
  if (!std::isfinite(m_best)) {
    v.basis = Verdict::Basis::none;
    s << "None of them has a defined median of " << primary.name()
      << " (no run that did not diverge has a value), so no tuning is named the more robust.";
    return;
  }
  std::vector<std::string> others, tied;
  for (const auto& [t, m] : med) {
    if (std::isfinite(m) && analysis::same_value(m, m_best)) {
      v.winners.push_back(t->name);
      tied.push_back("**" + t->name + "** " + with_unit(num(m), primary.unit));
    } else {
      others.push_back(with_unit(num(m), primary.unit) + " for " + t->name);
    }
  }
  const std::string what = "the median of " + primary.name() + " over the runs that did not diverge";
  if (v.winners.size() == 1) {
    v.basis = Verdict::Basis::primary_median;
    s << "By " << what << ", **" << v.winners[0] << "** is the more robust: " << with_unit(num(m_best), primary.unit)
      << " against ";
    for (std::size_t i = 0; i < others.size(); ++i) s << (i ? (i + 1 == others.size() ? " and " : ", ") : "") << others[i];
    s << ".";
    return;
  }
  v.basis = Verdict::Basis::tie;
  s << "By " << what << " they tie: ";
  for (std::size_t i = 0; i < tied.size(); ++i) s << (i ? (i + 1 == tied.size() ? " and " : ", ") : "") << tied[i];
  s << " are the same value within 1e-9 (relative to max(1, |value|))";
  if (!others.empty()) {
    s << ", against ";
    for (std::size_t i = 0; i < others.size(); ++i) s << (i ? ", " : "") << others[i];
  }
  s << ", so no single tuning is named the more robust.";
}

}  // namespace

Verdict decide(const std::vector<TuningStats>& tunings, const IndexId& primary) {
  Verdict v;
  std::vector<const TuningStats*> with_runs;
  for (const auto& t : tunings)
    if (t.runs > 0) with_runs.push_back(&t);
  if (with_runs.size() < 2) {
    v.text = with_runs.empty() ? "No tuning has a run: there is nothing to compare."
                               : "Only one tuning (" + with_runs[0]->name + ") has runs: it failed in " +
                                     proportion_text(with_runs[0]->failures.failed) + "; there is nothing to compare it with.";
    return v;
  }
  const TuningStats* best = with_runs[0];
  for (const auto* t : with_runs)
    if (t->failures.failed.rate < best->failures.failed.rate) best = t;
  std::vector<const TuningStats*> overlap, worse;
  for (const auto* t : with_runs) (t == best || !separated_below(best->failures.failed, t->failures.failed) ? overlap : worse).push_back(t);

  std::ostringstream s;
  if (overlap.size() == 1) {
    v.basis = Verdict::Basis::failure_rate;
    v.winners = {best->name};
    s << "**" << best->name << "** is the more robust tuning by its failure rate: it failed in "
      << proportion_text(best->failures.failed) << ", against " << failure_list(worse)
      << ". Its 95 % interval lies below every other tuning's, so the difference is not an accident of the sample.";
    v.text = s.str();
    return v;
  }
  std::vector<std::string> names;
  for (const auto* t : overlap) names.push_back(t->name);
  v.contenders = names;
  s << "The failure rates of " << join(names) << " do not separate (" << failure_list(overlap)
    << "; their 95 % intervals overlap)";
  if (!worse.empty()) {
    std::vector<std::string> wn;
    for (const auto* t : worse) wn.push_back(t->name);
    s << "; " << join(wn) << (wn.size() > 1 ? " fail" : " fails") << " more often (" << failure_list(worse)
      << ", intervals above " << best->name << "'s) and " << (wn.size() > 1 ? "are" : "is") << " not considered further";
  }
  s << ". ";
  decide_by_median(overlap, primary, v, s);
  v.text = s.str();
  return v;
}

// ---------------------------------------------------------------------------------------------
// The report.

CampaignReport build_report(const CampaignInfo& info, std::vector<RunRow> runs, const ReportOptions& options) {
  CampaignReport rep;
  rep.info = info;
  rep.primary = index_id(options.primary.index, options.primary.channel, info.model);
  for (const auto& r : runs)
    if (r.outputs.size() != info.model.outputs.size() || r.inputs.size() != info.model.inputs.size())
      throw std::invalid_argument("run " + r.run_key + ": " + std::to_string(r.outputs.size()) + " outputs and " +
                                  std::to_string(r.inputs.size()) + " inputs, the campaign's " + info.model.describe());
  std::stable_sort(runs.begin(), runs.end(), [](const RunRow& a, const RunRow& b) {
    return a.tuning != b.tuning ? a.tuning < b.tuning : a.sample < b.sample;
  });
  std::set<std::string> factors, names;
  for (const auto& r : runs) {
    for (const auto& [k, x] : r.factors) factors.insert(k);
    names.insert(r.tuning);
  }
  for (const auto& [name, yaml] : info.tunings_yaml) names.insert(name);
  rep.factors.assign(factors.begin(), factors.end());
  for (const auto& f : rep.factors) {
    if (f.rfind("plant.scale.", 0) == 0) rep.mismatch_factors.push_back(f);
    std::set<double> values;
    for (const auto& r : runs)
      if (const auto it = r.factors.find(f); it != r.factors.end()) values.insert(it->second);
    if (values.size() > 1) rep.varied_factors.push_back(f);
  }
  for (const auto& name : names) {
    std::vector<RunRow> mine;
    for (const auto& r : runs)
      if (r.tuning == name) mine.push_back(r);
    TuningStats t = tuning_stats(name, mine, rep.mismatch_factors, rep.primary, info.model);
    if (const auto m = info.tunings_method.find(name); m != info.tunings_method.end()) t.method = m->second;
    std::string why;
    t.nominal_sdi = nominal_sdi(info, name, &why);
    if (!std::isfinite(t.nominal_sdi)) rep.warnings.push_back("nominal SDI of " + name + " unavailable: " + why);
    if (mine.empty()) rep.warnings.push_back("tuning " + name + " has no runs");
    rep.tunings.push_back(std::move(t));
  }
  rep.runs = std::move(runs);
  rep.verdict = decide(rep.tunings, rep.primary);
  return rep;
}

CampaignReport analyze_campaign(const CampaignReader& reader, const ReportOptions& options) {
  CampaignReport rep = build_report(reader.info(), reader.runs(), options);
  rep.file = reader.file();
  if (rep.runs.empty()) throw std::runtime_error(reader.file().string() + ": the campaign database holds no run");
  for (const auto& t : rep.tunings)
    if (!t.worst_run.empty() && !reader.trajectory(t.worst_run).empty()) rep.trajectories = true;
  return rep;
}

// ---------------------------------------------------------------------------------------------
// Writers.

namespace {

std::string meta(const CampaignReport& r, const std::string& key) {
  const auto it = r.info.meta.find(key);
  return it == r.info.meta.end() ? std::string("?") : it->second;
}

// "phi [rad], theta [rad]": names with their units.
std::string channel_list(const std::vector<Channel>& c) {
  std::string s;
  for (const auto& x : c) s += (s.empty() ? "" : ", ") + x.name + (x.unit.empty() ? "" : " [" + x.unit + "]");
  return s;
}

std::string survival_cell(const MismatchSurvival& m) {
  if (m.runs == 0) return "–";
  if (m.all_survived) return "≥ " + num(m.survived) + " (no failure up to the largest tested)";
  if (std::isnan(m.survived)) return "none (fails at " + num(m.first_failure) + ", the smallest tested)";
  return num(m.survived) + " (first failure at " + num(m.first_failure) + ")";
}

const RunRow* run_by_key(const CampaignReport& r, const std::string& key) {
  for (const auto& x : r.runs)
    if (x.run_key == key) return &x;
  return nullptr;
}

std::string flags_of(const RunRow& r) {
  std::vector<std::string> f;
  if (r.status != "ok") f.push_back(r.status);
  if (r.diverged && r.status != "diverged") f.push_back("diverged");
  if (r.outside) f.push_back("outside T-S (" + std::to_string(r.outside_steps) + " steps)");
  if (r.saturated) f.push_back("saturated (" + std::to_string(r.longest_saturation) + " samples)");
  if (r.not_settled) f.push_back("not settled");
  if (f.empty()) return "ok";
  std::string s;
  for (const auto& x : f) s += (s.empty() ? "" : ", ") + x;
  return s;
}

std::string factors_of(const RunRow& r) {
  std::string s;
  for (const auto& [k, v] : r.factors) s += (s.empty() ? "" : ", ") + k + " " + num(v);
  return s.empty() ? "–" : s;
}

}  // namespace

namespace {

// Title, campaign, factors' ranges, warnings and the verdict with its rule.
void write_head(std::ostream& md, const CampaignReport& r) {
  md << "# Campaign report: " << r.file.filename().string() << "\n\n"
     << "Campaign `" << meta(r, "file") << "` (SHA-256 " << meta(r, "file_hash").substr(0, 12) << "), base scenario `"
     << meta(r, "base_scenario") << "`, " << meta(r, "samples") << " samples (" << meta(r, "sampling") << ", seed "
     << meta(r, "seed") << ") per tuning, " << r.tunings.size() << " tunings, " << r.runs.size() << " runs, "
     << r.info.model.describe() << ".\n\n";
  if (!r.factors.empty()) {
    md << "Factors (range over the runs):";
    for (const auto& f : r.factors) {
      double lo = INFINITY, hi = -INFINITY;
      for (const auto& x : r.runs)
        if (const auto it = x.factors.find(f); it != x.factors.end()) {
          lo = std::min(lo, it->second);
          hi = std::max(hi, it->second);
        }
      md << (&f == &r.factors.front() ? " " : ", ") << "`" << f << "` [" << num(lo) << ", " << num(hi) << "]";
    }
    md << ".\n\n";
  }
  for (const auto& w : r.warnings) md << "- warning: " << w << "\n";
  if (!r.warnings.empty()) md << "\n";

  md << "## Verdict\n\n" << r.verdict.text << "\n\n"
     << "Rule: the tuning with the lowest failure rate is the more robust when its 95 % Wilson interval lies below "
        "every other tuning's; otherwise the lowest median of `"
     << r.primary.name() << "` among the tunings whose intervals overlap the lowest one's decides (equal values, "
        "within 1e-9 relative, are a tie).\n\n";

}

// Failure rates per tuning with their 95 % intervals.
void write_failures(std::ostream& md, const CampaignReport& r) {
  md << "## Failures\n\nA run fails when it diverged (integration failed, non-finite, or |y − y_des| beyond the "
        "campaign's limit), a premise left the T-S sector, a command sat on an input bound longer than the "
        "campaign's limit, an output ended outside its 2 % band, or the run threw (error). Rates over all runs of "
        "the tuning; [lo, hi] is the 95 % Wilson score interval of the overall rate.\n\n"
     << "| tuning | method | runs | failed | 95 % interval | diverged | outside T-S | saturated | not settled | error "
        "| nominal SDI |\n|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|\n";
  auto cell = [](const Proportion& p) { return std::to_string(p.k) + " (" + pct(p.rate) + ")"; };
  for (const auto& t : r.tunings) {
    const auto& f = t.failures;
    md << "| " << t.name << " | " << (t.method.empty() ? "–" : t.method) << " | " << t.runs << " | " << cell(f.failed)
       << " | [" << fmt("%.3g", 100 * f.failed.lo) << ", " << fmt("%.3g", 100 * f.failed.hi) << "] % | "
       << cell(f.diverged) << " | " << cell(f.outside) << " | " << cell(f.saturated) << " | " << cell(f.not_settled)
       << " | " << cell(f.error) << " | " << (std::isfinite(t.nominal_sdi) ? num(t.nominal_sdi) + " %" : "n/a")
       << " |\n";
  }
  md << "\nNominal SDI: 100·(1 − max_j ρ(A_j − B_j K_j)) of the tuning on the nominal model (the same for every "
        "run of a tuning).\n\n";

}

// The largest plant mismatch each tuning survived, per plant.scale.* factor.
void write_mismatch(std::ostream& md, const CampaignReport& r) {
  if (!r.mismatch_factors.empty()) {
    md << "## Largest mismatch survived\n\nPer `plant.scale.*` factor: the largest tested |scale − 1| such that "
          "every run of the tuning with |scale − 1| at or below it did not fail. The other factors vary at the same "
          "time, so a failure they cause counts too (the figure is conservative); \"≥\" means no run failed.\n\n"
       << "| tuning |";
    for (const auto& f : r.mismatch_factors) md << " " << f << " |";
    md << "\n|---|";
    for (std::size_t i = 0; i < r.mismatch_factors.size(); ++i) md << "---|";
    md << "\n";
    for (const auto& t : r.tunings) {
      md << "| " << t.name << " |";
      for (const auto& m : t.mismatch) md << " " << survival_cell(m) << " |";
      md << "\n";
    }
    md << "\n";
  }

}

// Index statistics per tuning.
void write_indexes(std::ostream& md, const CampaignReport& r) {
  md << "## Indexes\n\nPer tuning: median / p95 / worst, over the runs that did not diverge (status ok; their "
        "number is in the header). Median: the middle value (mean of the two middle ones for an even count); p95: "
        "nearest rank, the ⌈0.95 n⌉-th smallest value; worst: the largest (every index here is lower-is-better). "
        "A value that is undefined in a run (RT of an output that never reached 90 %, ST of an unsettled one) is "
        "left out and counted as n/a. Indexes on the true outputs of model `"
     << r.info.model.name << "`: RT, ST, OV and SE per output (" << channel_list(r.info.model.outputs)
     << "), VARU, CSE and CEE per input (" << channel_list(r.info.model.inputs)
     << "); max_abs_error is max_k max_i |y_i − y_des_i| after the last reference change and the settle window.\n\n"
     << "| index | unit |";
  for (const auto& t : r.tunings) md << " " << t.name << " (" << t.analysed << " runs) |";
  md << "\n|---|---|";
  for (std::size_t i = 0; i < r.tunings.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& id : all_index_ids(r.info.model)) {
    md << "| " << id.name() << " | " << id.unit << " |";
    for (const auto& t : r.tunings) {
      const IndexStats* s = t.find(id);
      md << " " << num(s->q.median) << " / " << num(s->q.p95) << " / " << num(s->worst);
      if (s->undefined) md << " (" << s->undefined << " n/a)";
      md << " |";
    }
    md << "\n";
  }
}

// The worst run of each tuning and the plots.
void write_worst_and_plots(std::ostream& md, const CampaignReport& r) {
  md << "\n## Worst runs\n\nPer tuning: a diverged or errored run first, then another failed run, then the largest `"
     << r.primary.name() << "`.\n\n| tuning | run | factors | outcome | " << r.primary.name() << " |\n|---|---|---|---|---:|\n";
  for (const auto& t : r.tunings) {
    const RunRow* w = run_by_key(r, t.worst_run);
    if (!w) continue;
    md << "| " << t.name << " | " << w->run_key << " | " << factors_of(*w) << " | " << flags_of(*w) << " | "
       << num(index_of(*w, r.primary)) << " |\n";
  }
  md << "\n## Plots\n\n";
  const auto files = plot_files(r);
  for (const auto& f : files) {
    if (f.rfind("worst_", 0) == 0 && !r.trajectories) continue;
    md << "![" << f << "](" << f << ")\n\n";
  }
  if (!r.trajectories)
    md << "The worst runs' trajectories are not plotted: the database kept no trajectory (run `tsmpc-campaign run` "
          "with `--trajectories`).\n\n";
}

}  // namespace

void write_markdown(std::ostream& md, const CampaignReport& r) {
  write_head(md, r);
  write_failures(md, r);
  write_mismatch(md, r);
  write_indexes(md, r);
  write_worst_and_plots(md, r);
}

void write_summary_markdown(std::ostream& md, const CampaignReport& r) {
  md << "| tuning | method | runs | failed | 95 % interval | diverged | not settled | " << r.primary.name()
     << " median / p95 / worst" << (r.primary.unit.empty() ? "" : " [" + r.primary.unit + "]") << " |";
  for (const auto& f : r.mismatch_factors) md << " survived " << f << " |";
  md << "\n|---|---|---:|---:|---|---:|---:|---|";
  for (std::size_t i = 0; i < r.mismatch_factors.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& t : r.tunings) {
    const auto& f = t.failures;
    const IndexStats* s = t.find(r.primary);
    md << "| " << t.name << " | " << (t.method.empty() ? "–" : t.method) << " | " << t.runs << " | " << f.failed.k
       << " (" << pct(f.failed.rate) << ") | [" << fmt("%.3g", 100 * f.failed.lo) << ", " << fmt("%.3g", 100 * f.failed.hi)
       << "] % | " << f.diverged.k << " | " << f.not_settled.k << " | " << num(s->q.median) << " / " << num(s->q.p95)
       << " / " << num(s->worst) << " |";
    for (const auto& m : t.mismatch) {
      if (m.runs == 0)
        md << " – |";
      else if (m.all_survived)
        md << " ≥ " << num(m.survived) << " |";
      else if (std::isnan(m.survived))
        md << " none (" << num(m.first_failure) << " fails) |";
      else
        md << " " << num(m.survived) << " (" << num(m.first_failure) << " fails) |";
    }
    md << "\n";
  }
  md << "\n" << r.verdict.text << "\n";
}

void write_indexes_csv(const fs::path& file, const CampaignReport& r) {
  std::ostringstream o;
  o << "tuning,index,channel,runs,undefined,median,p95,worst,min,max\n";
  for (const auto& t : r.tunings)
    for (const auto& s : t.indexes)
      o << csv_field(t.name) << "," << s.id.index << "," << s.id.channel_name
        << "," << s.q.n << "," << s.undefined << "," << csv_num(s.q.median) << "," << csv_num(s.q.p95) << ","
        << csv_num(s.worst) << "," << csv_num(s.q.min) << "," << csv_num(s.q.max) << "\n";
  write_file(file, o.str());
}

void write_failures_csv(const fs::path& file, const CampaignReport& r) {
  std::ostringstream o;
  o << "tuning,flag,k,n,rate,wilson_lo,wilson_hi\n";
  for (const auto& t : r.tunings) {
    const auto& f = t.failures;
    for (const auto& [name, p] : {std::pair{"diverged", f.diverged}, std::pair{"outside", f.outside},
                                  std::pair{"saturated", f.saturated}, std::pair{"not_settled", f.not_settled},
                                  std::pair{"error", f.error}, std::pair{"failed", f.failed}})
      o << csv_field(t.name) << "," << name << "," << p.k << "," << p.n << "," << csv_num(p.rate) << ","
        << csv_num(p.lo) << "," << csv_num(p.hi) << "\n";
  }
  write_file(file, o.str());
}

void write_mismatch_csv(const fs::path& file, const CampaignReport& r) {
  std::ostringstream o;
  o << "tuning,factor,runs,max_tested,survived,first_failure,all_survived\n";
  for (const auto& t : r.tunings)
    for (const auto& m : t.mismatch)
      o << csv_field(t.name) << "," << csv_field(m.factor) << "," << m.runs << "," << csv_num(m.max_tested) << ","
        << csv_num(m.survived) << "," << csv_num(m.first_failure) << "," << (m.all_survived ? 1 : 0) << "\n";
  write_file(file, o.str());
}

void write_json(const fs::path& file, const CampaignReport& r) {
  using nlohmann::json;
  auto prop = [](const Proportion& p) {
    return json{{"k", p.k}, {"n", p.n}, {"rate", json_num(p.rate)}, {"wilson_lo", p.lo}, {"wilson_hi", p.hi}};
  };
  json j;
  j["file"] = r.file.string();
  json m = json::object();
  for (const auto& [k, v] : r.info.meta) m[k] = v;
  j["campaign"] = m;
  j["factors"] = r.factors;
  j["primary"] = r.primary.name();
  j["quantiles"] = "median: middle value (mean of the two middle); p95: nearest rank ceil(0.95 n); over runs with "
                   "status ok";
  j["interval"] = "Wilson score, 95 % (z = 1.959963984540054)";
  json ts = json::array();
  for (const auto& t : r.tunings) {
    json x;
    x["name"] = t.name;
    x["method"] = t.method;
    x["runs"] = t.runs;
    x["analysed"] = t.analysed;
    x["nominal_sdi"] = json_num(t.nominal_sdi);
    const auto& f = t.failures;
    x["failures"] = {{"diverged", prop(f.diverged)},       {"outside", prop(f.outside)}, {"saturated", prop(f.saturated)},
                     {"not_settled", prop(f.not_settled)}, {"error", prop(f.error)},     {"failed", prop(f.failed)}};
    json idx = json::object();
    for (const auto& s : t.indexes)
      idx[s.id.name()] = {{"runs", s.q.n},          {"undefined", s.undefined}, {"median", json_num(s.q.median)},
                          {"p95", json_num(s.q.p95)}, {"worst", json_num(s.worst)}, {"min", json_num(s.q.min)},
                          {"max", json_num(s.q.max)}};
    x["indexes"] = idx;
    json mm = json::array();
    for (const auto& s : t.mismatch)
      mm.push_back({{"factor", s.factor},
                    {"runs", s.runs},
                    {"max_tested", json_num(s.max_tested)},
                    {"survived", json_num(s.survived)},
                    {"first_failure", json_num(s.first_failure)},
                    {"all_survived", s.all_survived}});
    x["mismatch"] = mm;
    x["worst_run"] = t.worst_run;
    ts.push_back(x);
  }
  j["tunings"] = ts;
  static const char* kBasis[] = {"failure_rate", "primary_median", "tie", "none"};
  j["verdict"] = {{"basis", kBasis[static_cast<int>(r.verdict.basis)]},
                  {"winners", r.verdict.winners},
                  {"contenders", r.verdict.contenders},
                  {"text", r.verdict.text}};
  j["warnings"] = r.warnings;
  write_file(file, j.dump(2) + "\n");
}

std::string file_safe(const std::string& name) {
  std::string s;
  for (char c : name)
    s += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-') ? c : '_';
  return s.empty() ? "_" : s;
}

std::vector<std::string> plot_files(const CampaignReport& r) {
  std::vector<std::string> f;
  for (const auto& i : kRunIndexes) f.push_back("box_" + i + ".png");
  f.push_back(std::string("box_") + kMaxAbsError + ".png");
  for (const auto& x : r.varied_factors) f.push_back("vs_" + file_safe(x) + ".png");
  for (const auto& t : r.tunings) f.push_back("worst_" + file_safe(t.name) + ".png");
  return f;
}

}  // namespace tsmpc::campaign
