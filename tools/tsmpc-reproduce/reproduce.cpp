// The pipeline of tsmpc-reproduce (see reproduce.hpp). It only wires the libraries together:
// tuning (tune_analytical, run_pso, closed_loop_cost, region_model), control (config, prediction,
// tuning files), the distributed system (tsmpc-launch as a subprocess), recording (RunReader)
// and analysis (analyze_run, compare_runs, plot_compare).
#include "reproduce.hpp"

#include <signal.h>
#include <yaml-cpp/yaml.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <future>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <vector>

#include "analysis/analysis.hpp"
#include "conclusions.hpp"
#include "pipeline.hpp"
#include "control/config.hpp"
#include "control/prediction.hpp"
#include "proc/exit_code.hpp"
#include "proc/files.hpp"
#include "proc/process.hpp"
#include "recording/run_db.hpp"
#include "robustness.hpp"
#include "tuning/analytical.hpp"
#include "tuning/certify.hpp"
#include "tuning/pso.hpp"
#include "tuning/report.hpp"

namespace tsmpc::reproduce {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace pipeline;

// The paper's report is that of the paper's model; any other model gets the study report.
bool is_paper_model(const control::SystemConfig& cfg) { return cfg.model->name() == "qtw"; }

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// An input (the configuration against the campaign) is refused: exit code bad_input.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

void info(const Options& o, const std::string& msg) {
  if (!o.quiet) std::fprintf(stderr, "tsmpc-reproduce: %s\n", msg.c_str());
}

// ---------------------------------------------------------------------------------------------
// Step 1 helpers.

/// The analytical tuner's lambda step (III-C, eq. 21-22: lambda = lambda_factor diag(Phi'Phi))
/// applied at fixed horizons, for Table I's (Nc, Np). The library runs this step only at the
/// horizons its own III-A/III-B chose, so this calls its pieces (region_model, the core's
/// prediction_matrices and unconstrained_gains) with the library's lambda_factor.

FixedHorizonResult analytical_lambda_at(const control::SystemConfig& cfg, int nc, int np,
                                        const tuning::AnalyticalSettings& s) {
  const auto t0 = Clock::now();
  FixedHorizonResult r;
  r.tuning.method = "analytical";
  const int nv = cfg.model->nv();
  r.tuning.regions.resize(static_cast<std::size_t>(nv));
  r.rho.resize(static_cast<std::size_t>(nv));
  for (int j = 0; j < nv; ++j) {
    const control::AugmentedModel a = tuning::region_model(cfg, j + 1);
    const control::PredictionMatrices p = control::prediction_matrices(a, np, nc);
    auto& t = r.tuning.regions[static_cast<std::size_t>(j)];
    t.region = j + 1;
    t.nc = nc;
    t.np = np;
    t.lambda = s.lambda_factor * (p.Phi.transpose() * p.Phi).diagonal();
    r.rho[static_cast<std::size_t>(j)] = control::unconstrained_gains(a, p, t.lambda).spectral_radius;
  }
  r.wall_time_s = seconds_since(t0);
  return r;
}

/// The system file of one run: the configuration with scenario.steps set and the run's tuning
/// inline (so the recorded configuration is the one that ran; the workers also get the file).
fs::path write_system_file(const Options& o, const control::SystemConfig& cfg, const control::TuningSet& t,
                           const fs::path& file) {
  // The copy lives elsewhere: its model file is named absolutely.
  YAML::Node root = YAML::Load(control::with_model_named_absolutely(cfg.source_text, o.config.parent_path()));
  root["scenario"]["steps"] = cfg.scenario.steps;
  root["tuning"] = control::tuning_to_yaml(t);
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << root;
  {
    std::ofstream f(file, std::ios::trunc);
    f << "# written by tsmpc-reproduce from " << o.config.string() << "\n" << out.c_str() << "\n";
    if (!f.flush()) throw Failure(file.string() + ": cannot write");
  }
  control::load_system_config(file.string());  // validates what the services will read
  return file;
}

// ---------------------------------------------------------------------------------------------
// Step 2: one distributed run through tsmpc-launch.

std::string tail_of(const fs::path& file, std::size_t lines) {
  std::ifstream f(file);
  std::vector<std::string> all;
  for (std::string l; std::getline(f, l);) all.push_back(l);
  std::string out;
  for (std::size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i) out += "    " + all[i] + "\n";
  return out;
}

// ---------------------------------------------------------------------------------------------
// The three experiments.

void run_distributed(const Options& o, const control::SystemConfig& cfg, Experiment& e) {
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    std::error_code ec;
    fs::remove(fs::path(e.db.string() + suffix), ec);
  }
  const fs::path launch = o.bin_dir / "tsmpc-launch";
  const std::vector<std::string> argv = {launch.string(), "up", "-f", o.compose.string(), "--bin-dir",
                                         o.bin_dir.string(), "-p", "tsmpc-repro-" + std::to_string(o.domain)};
  std::map<std::string, std::string> env = {{"TSMPC_DOMAIN", std::to_string(o.domain)},
                                            {"TSMPC_SYSTEM", e.system_file.string()},
                                            {"TSMPC_DB", e.db.string()},
                                            {"TSMPC_MODE", "lockstep"}};
  for (int j = 1; j <= cfg.model->nv(); ++j) env["TSMPC_TUNING_OA" + std::to_string(j)] = e.tuning_file.string();
  info(o, "run '" + e.label + "': tsmpc-launch up (domain " + std::to_string(o.domain) + ", " +
              std::to_string(cfg.scenario.steps) + " steps, lockstep), log " + e.log.string());
  const auto t0 = Clock::now();
  proc::Options po;
  po.argv = argv;
  po.env = env;
  po.out = proc::Stream::file(e.log);
  po.err = proc::Stream::to_stdout();
  po.parent_death_signal = SIGTERM;  // the launcher stops its services if we die
  proc::Result res;
  try {
    res = proc::run(po, std::chrono::milliseconds(static_cast<long long>(o.run_timeout_s * 1000)),
                    std::chrono::seconds(20));
  } catch (const proc::SpawnError& x) {
    throw Failure("run '" + e.label + "': " + x.what());
  }
  const bool timed_out = res.timed_out;
  const int rc = res.exit.code();
  e.run_wall_s = seconds_since(t0);
  if (timed_out || rc != 0)
    throw Failure("run '" + e.label + "': tsmpc-launch " +
                  (timed_out ? "timed out after " + fmt("%.0f", o.run_timeout_s) + " s" : "exited with code " + std::to_string(rc)) +
                  "; last lines of " + e.log.string() + ":\n" + tail_of(e.log, 25));

  const recording::RunReader reader(e.db);
  const auto runs = reader.runs();
  if (runs.size() != 1)
    throw Failure(e.db.string() + ": expected exactly one run, found " + std::to_string(runs.size()));
  e.run_id = runs.front().run_id;
  e.report = analysis::analyze_run(reader, e.run_id);
  // The recorder must have ended the run; a missing side row (e.g. one controller_config row
  // the recorder did not receive) is reported, not fatal: SDI then uses the configuration's
  // tuning, which is the run's own (write_system_file puts it inline).
  if (!e.report.info.complete)
    throw Failure("run " + e.run_id + " in " + e.db.string() + " is incomplete (the recorder did not end it)");
  for (const auto& w : e.report.warnings) info(o, "warning: run '" + e.label + "': " + w);
  if (e.report.steps < cfg.scenario.steps)
    throw Failure("run " + e.run_id + ": " + std::to_string(e.report.steps) + " plant samples, expected " +
                  std::to_string(cfg.scenario.steps));
  info(o, "run '" + e.label + "': " + e.run_id + " done, " + std::to_string(e.report.steps) + " samples in " +
              fmt("%.1f", e.run_wall_s) + " s");
}

// ---------------------------------------------------------------------------------------------
// The paper's numbers (Tables I-IV), as published.

constexpr std::array<std::array<double, 3>, 4> kPaperLambdaMeta{
    {{0.9450, 1, 0.0297}, {0.0495, 1.6982, 3}, {0.1655, 2.2678, 0.0018}, {3, 2.9962, 2.9807}}};
constexpr std::array<std::array<double, 3>, 4> kPaperLambdaAna{
    {{0.0095, 0.008, 0.0067}, {0.0033, 0.0024, 0.005}, {0.0133, 0.065, 0.0065}, {0.051, 1.022, 0.0065}}};
/// [channel][index in kIndexNames order] = {metaheuristic, analytical}, in the paper's units.
constexpr std::array<std::array<std::array<double, 2>, 8>, 3> kPaper{{
    {{{2.1895, 1.9747}, {3.8713, 2.9816}, {1.2457, 0}, {0.0285, 0.0091}, {1.7764, 1.1102}, {5.4067, 5.1076},
      {1.6959, 1.3961}, {2.9198, 2.7208}}},
    {{{2.0893, 1.3022}, {3.8225, 2.6328}, {2.1384, 1.4898}, {0.0149, 0.0214}, {3.1086, 3.1086}, {5.3987, 5.1076},
      {1.6935, 1.3961}, {2.9121, 2.7208}}},
    {{{2.0358, 1.3415}, {3.7998, 2.6161}, {2.0401, 0}, {0.0245, 0.0002}, {1.9984, 1.2273}, {5.4068, 5.4026},
      {1.6959, 1.5961}, {2.9200, 2.9107}}},
}};
/// The paper's Tables II-IV, one per output of the quad-tilt-wing.
constexpr std::array<const char*, 3> kRoman{"II", "III", "IV"};
static_assert(kRoman.size() == kPaper.size());
constexpr std::size_t kPaperChannels = kPaper.size();
/// How the paper prints each index (its VARU, CSE and CEE columns are scaled).
constexpr std::array<const char*, 8> kPaperUnit{"s", "s", "%", "–", "%", "×1e-7", "×1e-4", "×1e-4"};
constexpr std::array<const char*, 8> kOurUnit{"s", "s", "%", "rad", "%", "(N m)²", "N² m² s", "N² m² s"};

enum class Verdict { Better, Worse, Tie, Undefined };

/// Analytical vs metaheuristic for one index. An undefined RT/ST (never rose / never settled)
/// counts as worse than a defined one. `exact`: the paper's printed values (ties are equal digits).
Verdict verdict(const std::string& index, double meta, double ana, bool exact) {
  const bool fm = std::isfinite(meta), fa = std::isfinite(ana);
  if (!fm && !fa) return Verdict::Undefined;
  if (!fa) return Verdict::Worse;
  if (!fm) return Verdict::Better;
  if (exact ? meta == ana : analysis::same_value(meta, ana)) return Verdict::Tie;
  const bool ana_lower = ana < meta;
  return ana_lower == analysis::lower_is_better(index) ? Verdict::Better : Verdict::Worse;
}

const char* to_text(Verdict v) {
  switch (v) {
    case Verdict::Better: return "better";
    case Verdict::Worse: return "worse";
    case Verdict::Tie: return "equal";
    case Verdict::Undefined: return "n/a";
  }
  return "n/a";
}

std::string same_direction(Verdict paper, Verdict ours) {
  if (paper == Verdict::Undefined || ours == Verdict::Undefined) return "n/a";
  return paper == ours ? "**yes**" : "no";
}

// ---------------------------------------------------------------------------------------------
// Step 3: the report.

void write_table1(std::ostream& md, const Inputs& in, const fs::path& doc_dir) {
  const auto& ex = *in.exps;
  md << "## Table I: tunings of the four local controllers\n\n"
     << "λ has one value per input and move (n_in·Nc values per region). Shown: the three values "
        "(u1, u2, u3) of the **first move**. Rules:\n\n"
     << "- **PSO** (metaheuristic, Nc 5, Np 29 fixed as Table I): one λ per input, the same on every move; "
        "found by the swarm (`tuning::run_pso`, seed " << in.o->seed << ", population " << in.o->pso_population
     << ", " << in.o->pso_iterations << " iterations, search box log10 λ in [" << num(in.pso->settings.log10_min)
     << ", " << num(in.pso->settings.log10_max) << "]).\n"
     << "- **analytical λ at (5, 29)**: the paper's eq. (21)-(22), λ = " << num(in.ana->settings.lambda_factor)
     << "·diag(Φ'Φ) of each region's model, at Table I's horizons; λ varies over the moves (the later moves "
        "see fewer prediction rows, so smaller values).\n"
     << "- **analytical (own Nc, Np)**: the whole tuner of sec. III (`tuning::tune_analytical`: Nc from the "
        "effective rank, Np from the stability step, λ by the same rule at those horizons).\n\n"
     << "Full tunings (every move): ";
  for (std::size_t k = 0; k < ex.size(); ++k)
    md << (k ? ", " : "") << "[" << ex[k].tuning_file.filename().string() << "](" << link(ex[k].tuning_file, doc_dir)
       << ")";
  md << " (in the work directory, not committed).\n\n";
  md << "| tuning | | OA1 | OA2 | OA3 | OA4 |\n|---|---|---|---|---|---|\n";
  for (std::size_t k = 0; k < ex.size(); ++k) {
    const auto& t = ex[k].tuning;
    md << "| " << ex[k].label << " | Nc / Np |";
    for (const auto& r : t.regions) md << " " << r.nc << " / " << r.np << " |";
    md << "\n| | λ, first move |";
    for (const auto& r : t.regions) md << " " << lambda_of_move(r.lambda, in.cfg->model->nu(), 0) << " |";
    md << "\n| | λ, last move |";
    for (const auto& r : t.regions) md << " " << lambda_of_move(r.lambda, in.cfg->model->nu(), r.nc - 1) << " |";
    md << "\n| | ρ(A − B K_mpc) |";
    for (const auto& r : t.regions) md << " " << fmt("%.6f", analysis::closed_loop_spectral_radius(*in.cfg, r)) << " |";
    const auto& c = ex[k].certificate;
    md << "\n| | blended loop (`tsmpc-tune certify`) | " << certificate_cell(c) << "; max ρ(A_i − B_i K_j) "
       << fmt("%.4f", c.max_rho_pairs) << " | | | |\n";
  }
  md << "| paper, metaheuristic | Nc / Np | 5 / 29 | 5 / 29 | 5 / 29 | 5 / 29 |\n| | λ |";
  for (const auto& l : kPaperLambdaMeta) md << " " << num(l[0]) << ", " << num(l[1]) << ", " << num(l[2]) << " |";
  md << "\n| paper, analytical | Nc / Np | 5 / 29 | 5 / 29 | 5 / 29 | 5 / 29 |\n| | λ |";
  for (const auto& l : kPaperLambdaAna) md << " " << num(l[0]) << ", " << num(l[1]) << ", " << num(l[2]) << " |";
  md << "\n\nThe analytical tuner's own horizons come from: ";
  for (const auto& g : in.ana->regions)
    md << (g.region > 1 ? "; " : "") << "OA" << g.region << " Nc " << g.tuning.nc << " (erank "
       << fmt("%.2f", g.nc.h0.erank) << " at Np0 " << g.nc.np0 << ", Nc0 " << g.nc.nc0 << "), Np " << g.tuning.np
       << " (" << g.np.rule << ")";
  md << ".\n\n"
     << "The blended-loop row certifies x+ = Σ_i Σ_j μ_i μ_j (A_i − B_i K_j) x, the unconstrained TSMPC loop "
        "on the blend of the augmented vertex models, for every membership sequence (LMIs solved with DSDP, "
        "docs/tuning.md section 5): the most conservative condition that holds with its decay rate "
        "(V(k+1) ≤ a² V(k)), or a periodic membership sequence along which that linear loop grows. It does "
        "not cover the input and rate bounds (active in these runs) nor the nonlinear plant outside its T-S "
        "sector.\n\n";
}

struct DirectionCount {
  int same = 0, differ = 0, undefined = 0;
  std::vector<std::string> same_rows, differ_rows;
  std::map<std::string, std::array<int, 2>> by_index;  ///< index -> {same, compared}
};

void write_tables_2_4(std::ostream& md, const Inputs& in, std::array<DirectionCount, 2>& counts) {
  const auto& ex = *in.exps;
  md << "## Tables II-IV: performance per output\n\n"
     << "Indexes as defined in `../shared/reference/tuning-and-metrics.md` sec. 3 (computed by "
        "`analysis::analyze_run` from the run databases of the distributed runs): RT 10-90 % rise time, ST 2 % "
        "settling time, OV overshoot in % of the step, SE |y_des − y| at the end, SDI = 100·(1 − max_j ρ_j) "
        "(one value per run), VARU the variance of u_i, CSE = Ts·Σu_i², CEE = Ts·ΣΔu_i². Our values are in "
        "physical units (column *unit*); the paper prints VARU, CSE and CEE scaled (column *paper unit*). "
        "*ana vs meta* says whether the analytical tuning is better, worse or equal to the metaheuristic on that "
        "row (lower is better, except SDI); *same* whether our row goes the same way as the paper's. "
        "An RT or ST that is undefined (the output never rose / never settled in the run) is `n/a` and counts as "
        "worse. The main comparison is PSO vs analytical λ at the same horizons (5, 29), as in the paper; the "
        "last two columns repeat the verdict for the analytical tuner's own horizons.\n\n";
  for (std::size_t c = 0; c < kPaperChannels; ++c) {
    const auto& ch0 = ex[0].report.channels[static_cast<std::size_t>(c)];
    md << "### Table " << kRoman[c] << ": y" << (c + 1) << " (" << ch0.output << ", input " << ch0.input << ")\n\n"
       << "| index | unit | " << ex[0].label << " | " << ex[1].label << " | " << ex[2].label
       << " | paper meta | paper ana | paper unit | paper: ana vs meta | ours (5, 29): ana vs meta | same | "
          "ours (own): ana vs meta | same |\n"
       << "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < analysis::kIndexNames.size(); ++i) {
      const std::string idx = analysis::kIndexNames[i];
      std::array<double, kRuns> v{};
      for (std::size_t k = 0; k < kRuns; ++k)
        v[k] = analysis::index_value(ex[k].report.channels[static_cast<std::size_t>(c)], idx);
      const auto& p = kPaper[static_cast<std::size_t>(c)][i];
      const Verdict vp = verdict(idx, p[0], p[1], true);
      const std::array<Verdict, 2> vo{verdict(idx, v[0], v[1], false), verdict(idx, v[0], v[2], false)};
      md << "| " << idx << " | " << kOurUnit[i] << " | " << num(v[0]) << " | " << num(v[1]) << " | " << num(v[2])
         << " | " << num(p[0]) << " | " << num(p[1]) << " | " << kPaperUnit[i] << " | " << to_text(vp);
      for (int m = 0; m < 2; ++m) {
        const std::string s = same_direction(vp, vo[static_cast<std::size_t>(m)]);
        md << " | " << to_text(vo[static_cast<std::size_t>(m)]) << " | " << s;
        auto& cnt = counts[static_cast<std::size_t>(m)];
        std::string row = "y";
        row += std::to_string(c + 1);
        row += ' ';
        row += idx;
        auto& bi = cnt.by_index[idx];
        if (s != "n/a") ++bi[1];
        if (s == "**yes**") ++bi[0];
        if (s == "n/a") ++cnt.undefined;
        else if (s == "no") { ++cnt.differ; cnt.differ_rows.push_back(row); }
        else { ++cnt.same; cnt.same_rows.push_back(row); }
      }
      md << " |\n";
    }
    std::string notes;
    for (std::size_t k = 0; k < kRuns; ++k) {
      const auto& ch = ex[k].report.channels[static_cast<std::size_t>(c)];
      if (!ch.note.empty()) notes += (notes.empty() ? "" : "; ") + ex[k].label + ": " + ch.note;
    }
    if (!notes.empty()) md << "\nNotes: " << notes << ".\n";
    md << "\n";
  }
}

std::string join(const std::vector<std::string>& v) {
  if (v.empty()) return "none";
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// Rows of the index group `idx` going the paper's way: {same, compared}.
std::pair<int, int> group(const DirectionCount& c, std::initializer_list<const char*> idx) {
  int same = 0, n = 0;
  for (const char* i : idx) {
    const auto it = c.by_index.find(i);
    if (it != c.by_index.end()) {
      same += it->second[0];
      n += it->second[1];
    }
  }
  return {same, n};
}

std::pair<double, double> lambda_range(const control::TuningSet& t) {
  double lo = 1e300, hi = 0;
  for (const auto& r : t.regions) {
    lo = std::min(lo, r.lambda.minCoeff());
    hi = std::max(hi, r.lambda.maxCoeff());
  }
  return {lo, hi};
}

// The numbers the conclusions are chosen by (main comparison: PSO = ex[0], analytical at (5, 29)
// = ex[1]); no wording.
Facts facts_of(const Inputs& in, const DirectionCount& m) {
  const auto& ex = *in.exps;
  const auto& g1 = in.ana->regions[0];
  const auto to_share = [](std::pair<int, int> p) { return Share{p.first, p.second}; };
  Facts f;
  f.speed = to_share(group(m, {"RT", "ST"}));
  f.energy = to_share(group(m, {"VARU", "CSE", "CEE"}));
  f.energy_ratio_min = 1e300;
  f.energy_ratio_max = -1e300;
  f.channels = static_cast<int>(kPaperChannels);
  for (std::size_t c = 0; c < kPaperChannels; ++c) {
    f.ov_ana[c] = ex[1].report.channels[c].ov;
    f.ov_pso[c] = ex[0].report.channels[c].ov;
    f.unsettled_ana += !ex[1].report.channels[c].settled;
    f.paper_sdi[c] = kPaper[c][4];
    for (const char* idx : {"VARU", "CSE", "CEE"}) {
      const double r = analysis::index_value(ex[0].report.channels[c], idx) /
                       analysis::index_value(ex[1].report.channels[c], idx);
      if (std::isfinite(r)) {
        f.energy_ratio_min = std::min(f.energy_ratio_min, r);
        f.energy_ratio_max = std::max(f.energy_ratio_max, r);
      }
    }
  }
  f.sdi_ana = ex[1].report.sdi;
  f.sdi_pso = ex[0].report.sdi;
  std::tie(f.lambda_ana_min, f.lambda_ana_max) = lambda_range(in.fixed->tuning);
  f.lambda_pso_min = 1e300;
  for (const auto& r : ex[0].tuning.regions) {
    f.lambda_pso_min = std::min(f.lambda_pso_min, r.lambda.minCoeff());
    f.lambda_pso_max = std::max(f.lambda_pso_max, r.lambda.maxCoeff());
  }
  f.lambda_paper_min = 1e300;
  for (const auto& l : kPaperLambdaAna)
    for (double v : l) {
      f.lambda_paper_min = std::min(f.lambda_paper_min, v);
      f.lambda_paper_max = std::max(f.lambda_paper_max, v);
    }
  for (const auto& g : in.ana->regions) {
    f.gamma.push_back(g.np.lmi.gamma);
    f.np_found += g.np.identification_found;
    f.np_identified += g.np.rule == "element-based identification";
  }
  f.gamma_max = in.ana->settings.gamma_max;
  f.np_rule = g1.np.rule;
  f.np = g1.tuning.np;
  f.np_max = in.ana->settings.np_max;
  f.rho = g1.rho;
  f.x_target = g1.np.x_target;
  f.x_np_max = NAN;
  for (const auto& c : g1.np.candidates)
    if (c.np == f.np_max) f.x_np_max = c.x_np;
  return f;
}

void write_cost_table(std::ostream& md, const Inputs& in) {
  md << "## Discussion\n\n"
     << "### Closed-loop cost (in-process, the PSO's objective)\n\n"
     << "J = Σ ITAE_i + " << num(in.pso->settings.cost.energy_weight)
     << "·Σ CSE_i + (QP steps not solved), on the nonlinear plant (`tuning::closed_loop_cost`), for each tuning:\n\n"
     << "| tuning | J | ITAE φ, θ, ψ | CSE sum | QP failures | SDI (distributed run) |\n|---|---|---|---|---|---|\n";
  write_cost_rows(md, in);
}

void write_directions(std::ostream& md, const Inputs& in, const std::array<DirectionCount, 2>& counts) {
  const auto& m = counts[0];
  const auto& own = counts[1];
  md << "\n### Which rows go the paper's way\n\n"
     << "Main comparison (both at Nc 5, Np 29): **" << m.same << " of " << (m.same + m.differ + m.undefined)
     << " rows** go the same way as the paper (" << m.differ << " do not, " << m.undefined << " undefined).\n\n"
     << "- same direction: " << join(m.same_rows) << ";\n"
     << "- opposite direction: " << join(m.differ_rows) << ".\n\n"
     << "With the analytical tuner's own horizons (" << horizons_of((*in.exps)[2].tuning) << "): " << own.same
     << " same, " << own.differ << " opposite, " << own.undefined << " undefined (same: " << join(own.same_rows)
     << ").\n\n"
     << "Per index, rows (of the three outputs) going the paper's way in the main comparison:";
  for (const char* idx : analysis::kIndexNames) {
    const auto [sm, n] = group(m, {idx});
    md << " " << idx << " " << sm << "/" << n << (std::string(idx) == "CEE" ? ".\n\n" : ",");
  }
}

void write_discussion(std::ostream& md, const Inputs& in, const std::array<DirectionCount, 2>& counts) {
  const auto& g1 = in.ana->regions[0];
  write_cost_table(md, in);
  write_directions(md, in, counts);
  const Facts f = facts_of(in, counts[0]);
  md << "The paper's claim is that the analytical tuning is faster (RT, ST), overshoots less (OV) and uses less "
        "energy (VARU, CSE, CEE), at a somewhat smaller stability degree (its SDI rows). Here the speed rows go the "
        "paper's way in "
     << f.speed.same << " of " << f.speed.n << " cases and the energy rows in " << f.energy.same << " of "
     << f.energy.n << ". " << speed_conclusion(f) << energy_conclusion(f) << overshoot_conclusion(f)
     << static_error_conclusion(f) << sdi_conclusion(f) << "\n\n"
     << "### Why the digits (and some directions) cannot match\n\n"
     << "1. **The paper's vehicle numbers are not published.** Inertias, rotor constant, arm length and the "
        "actuator/rate bounds used here are those of `../shared/reference/model-and-scenario.md` (our "
        "configuration " << in.o->config.generic_string() << "), not the authors'. Only the direction of each row "
        "can be compared, never the digits; the paper's VARU/CSE/CEE magnitudes (1e-7, 1e-4) also imply other "
        "units or input magnitudes than ours.\n"
     << "2. **The scaling is unknown, and λ = ½·diag(Φ'Φ) is scale-dependent.** On our model the rule gives λ from "
     << num(f.lambda_ana_min) << " to " << num(f.lambda_ana_max) << " at (5, 29), the paper's Table I shows "
     << num(f.lambda_paper_min) << "-" << num(f.lambda_paper_max) << ". The value of λ "
        "depends on the units of u and y (with u = S ũ the rule gives λ̃ = S²λ); the closed loop of the rule is "
        "invariant to input scaling and to a uniform output scaling (docs/tuning.md, III-C), so the paper's "
        "values point to a different model, a non-uniform output scaling or another output weight, none of which "
        "is published. " << lambda_conclusion(f) << "\n"
     << "3. " << gamma_conclusion(f) << "\n"
     << "4. **Nc depends on the \"large\" initial horizons.** The effective rank gives Nc "
     << g1.tuning.nc << " at Np0 " << g1.nc.np0 << ", Nc0 " << g1.nc.nc0 << ", λ0 " << num(g1.nc.lambda0)
     << "; other initial horizons give other Nc (docs/tuning.md, III-A). The paper reports 5 for its model.\n"
     << "5. **The metaheuristic is ours.** The paper's ref. [15] does not give the algorithm, cost, population or "
        "budget; ours is a seeded PSO on Σ ITAE + energy (docs/tuning.md sec. 2). A different cost would move "
        "PSO's rows.\n\n"
     << overall_conclusion(f) << "\n\n";
}

void write_report(const Inputs& in) {
  const Options& o = *in.o;
  const fs::path doc_dir = o.out_doc.has_parent_path() ? o.out_doc.parent_path() : fs::path(".");
  std::ostringstream md;
  const auto& ex = *in.exps;
  md << "# Reproduction of the paper's experiment (Tables I-IV, Figures 3-4)\n\n"
     << "Generated by `tsmpc-reproduce` (tools/tsmpc-reproduce) — do not edit by hand. Command:\n\n"
     << "    " << o.command_line << "\n\n"
     << "Scenario: " << in.cfg->scenario.name << " from `" << o.config.generic_string() << "`, Ts "
     << num(in.cfg->scenario.Ts) << " s, " << in.cfg->scenario.steps << " samples, reference steps";
  for (const auto& r : in.cfg->scenario.references)
    md << " at t = " << num(r.t) << " s to y_des = [" << join_values(r.y_des) << "] rad";
  md << ". Each tuning ran on the distributed system (" << in.cfg->model->nv() + kServicesBesideWorkers
     << " processes over Fast DDS, `tsmpc-launch up -f "
     << o.compose.generic_string() << "`, lockstep mode, DDS domain " << o.domain
     << "), recorded into its own run database and analysed from it. Three runs:\n\n";
  for (const auto& e : ex) md << "- **" << e.label << "** (`" << e.key << "`)\n";
  md << "\nSame command, same tables: the PSO is seeded (one `std::mt19937_64`, evaluation order fixed), the "
        "analytical tuner is deterministic, the runs are lockstep. Only the last section (timings, run ids, "
        "solve times) changes between two runs.\n\n";
  std::array<DirectionCount, 2> counts;
  write_table1(md, in, doc_dir);
  write_tables_2_4(md, in, counts);
  md << "## Figures 3-4\n\nAll three runs overlaid (drawn by `analysis::plot_compare`, gnuplot).\n\n"
     << "**Figure 3: outputs and references.**\n\n![Figure 3: outputs](" << link(in.figures[0], doc_dir) << ")\n\n"
     << "**Figure 4: control signals (blended commands) and their bounds.**\n\n![Figure 4: control signals]("
     << link(in.figures[1], doc_dir) << ")\n\n";
  write_discussion(md, in, counts);
  write_robustness(md, in, "## Beyond the paper: robustness", "; docs/robustness.md has the study");
  write_volatile(md, in, doc_dir);
  write_doc(o, md.str());
}
// The three tunings and their wall times.
struct Tunings {
  tuning::AnalyticalSettings as{};
  tuning::PsoSettings ps;
  tuning::AnalyticalResult ana;
  FixedHorizonResult fixed;
  tuning::PsoResult pso;
  double ana_wall = 0, pso_wall = 0;
};

Tunings tune(const Options& o, const control::SystemConfig& cfg) {
  Tunings t;
  info(o, "tuning: analytical (tune_analytical, " + std::to_string(cfg.model->nv()) + " regions)");
  auto t0 = Clock::now();
  t.ana = tuning::tune_analytical(cfg, t.as);
  t.ana_wall = seconds_since(t0);
  t.ps.population = o.pso_population;
  t.ps.iterations = o.pso_iterations;
  t.ps.seed = o.seed;
  t.ps.threads = o.pso_threads;
  tuning::validate(t.ps);
  t.fixed = analytical_lambda_at(cfg, t.ps.nc, t.ps.np, t.as);
  info(o, "tuning: analytical " + horizons_of(t.ana.tuning) + " in " + fmt("%.2f", 1e3 * t.ana_wall) +
              " ms; analytical lambda at (" + std::to_string(t.ps.nc) + ", " + std::to_string(t.ps.np) + ") in " +
              fmt("%.3f", 1e3 * t.fixed.wall_time_s) + " ms");
  info(o, "tuning: PSO (seed " + std::to_string(o.seed) + ", population " + std::to_string(t.ps.population) + ", " +
              std::to_string(t.ps.iterations) + " iterations, Nc " + std::to_string(t.ps.nc) + ", Np " +
              std::to_string(t.ps.np) + ")");
  auto progress = [&](const tuning::PsoProgress& p) {
    if (!o.quiet)
      std::fprintf(stderr, "tsmpc-reproduce: pso iteration %3d/%d  best cost %.6f  evaluations %ld  elapsed %.2f s\n",
                   p.iteration, p.iterations, p.best_cost, p.evaluations, p.elapsed_s);
  };
  t0 = Clock::now();
  t.pso = tuning::run_pso(cfg, t.ps, progress);
  t.pso_wall = seconds_since(t0);
  return t;
}

// The three experiments with their files; the tuning files written, each tuning's in-process
// cost.
std::array<Experiment, kRuns> experiments(const Options& o, const control::SystemConfig& cfg, const Tunings& t) {
  std::array<Experiment, kRuns> ex;
  const std::string horizons = "(" + std::to_string(t.ps.nc) + ", " + std::to_string(t.ps.np) + ")";
  ex[0].key = "pso";
  ex[0].label = "PSO " + horizons;
  ex[0].tuning = t.pso.tuning;
  ex[1].key = "analytical-nc" + std::to_string(t.ps.nc) + "-np" + std::to_string(t.ps.np);
  ex[1].label = "analytical λ " + horizons;
  ex[1].tuning = t.fixed.tuning;
  ex[2].key = "analytical";
  // A study's label stays short for its many regions (its tuning table has each one's horizons).
  ex[2].label = "analytical own (" + (is_paper_model(cfg) ? horizons_of(t.ana.tuning) : horizon_ranges(t.ana.tuning)) + ")";
  ex[2].tuning = t.ana.tuning;
  for (auto& e : ex) {
    e.tuning_file = o.work / ("tuning-" + e.key + ".yaml");
    e.system_file = o.work / ("system-" + e.key + ".yaml");
    e.db = o.work / ("run-" + e.key + ".db");
    e.log = o.work / ("launch-" + e.key + ".log");
  }
  control::write_tuning_file(ex[0].tuning_file.string(), t.pso.tuning, tuning::pso_extra(cfg, t.pso));
  YAML::Node extra;
  extra["inputs"]["rule"] = "lambda = lambda_factor * diag(Phi'Phi) at fixed horizons (paper eq. 21-22)";
  extra["inputs"]["lambda_factor"] = t.as.lambda_factor;
  extra["inputs"]["nc"] = t.ps.nc;
  extra["inputs"]["np"] = t.ps.np;
  extra["inputs"]["configuration"] = o.config.string();
  for (double r : t.fixed.rho) extra["diagnostics"]["rho"].push_back(r);
  extra["diagnostics"]["wall_time_s"] = t.fixed.wall_time_s;
  control::write_tuning_file(ex[1].tuning_file.string(), t.fixed.tuning, extra);
  control::write_tuning_file(ex[2].tuning_file.string(), t.ana.tuning, tuning::analytical_extra(cfg, t.ana));
  for (auto& e : ex) {
    write_system_file(o, cfg, e.tuning, e.system_file);
    e.cost = tuning::closed_loop_cost(cfg, e.tuning, t.ps.cost);
  }
  return ex;
}

// The blended-loop certificate of each tuning (label, tuning), in order.
std::vector<tuning::CertifyResult> certificates(const Options& o, const control::SystemConfig& cfg,
                                                const std::vector<std::pair<std::string, control::TuningSet>>& tunings) {
  std::vector<tuning::CertifyResult> out;
  for (const auto& [label, t] : tunings) {
    tuning::CertifySettings cs;
    cs.stop_at_first = true;
    cs.counterexample_first = true;
    cs.bisect = o.certificate_bisect;
    out.push_back(tuning::certify(tuning::blended_loop(cfg, t), cs));
    info(o, "certificate of " + label + ": " + out.back().verdict + " (" + fmt("%.2f", out.back().seconds) + " s)");
  }
  return out;
}

// compare.md and compare.csv in the work directory; the overlay plots in work/plots.
fs::path compare_and_plot(const Options& o, const std::array<Experiment, kRuns>& ex) {
  std::vector<analysis::RunReport> reports;
  for (const auto& e : ex) reports.push_back(e.report);
  const analysis::Comparison cmp = analysis::compare_runs(reports);
  {
    std::ofstream f(o.work / "compare.md");
    analysis::write_markdown(f, cmp, reports);
  }
  analysis::write_compare_csv(o.work / "compare.csv", cmp);
  std::vector<std::string> plot_labels;
  for (const auto& e : ex) {
    std::string l = e.label;
    for (const std::string greek : {"λ"}) {
      for (auto p = l.find(greek); p != std::string::npos; p = l.find(greek)) l.replace(p, greek.size(), "lambda");
    }
    plot_labels.push_back(l);
  }
  analysis::PlotOptions po;
  po.width = 900;
  po.height = 675;
  const fs::path plot_dir = o.work / "plots";
  analysis::plot_compare(reports, plot_labels, plot_dir, po);
  return plot_dir;
}

// The configuration, and the robustness campaign against it (before the long steps, so a bad
// input fails at once and nothing is written). Throws control::ConfigError or BadInput.
control::SystemConfig checked_inputs(const Options& o) {
  control::SystemConfig cfg = control::load_system_config(o.config.string());
  if (o.steps > 0) cfg.scenario.steps = o.steps;
  if (o.robustness_samples > 0) {
    const std::string campaign_model = robustness_campaign_model(o.robustness_campaign);
    if (campaign_model != cfg.model->name())
      throw BadInput("--robustness-campaign " + o.robustness_campaign.string() + ": its base flies model '" +
                     campaign_model + "', --config " + o.config.string() + " flies model '" + cfg.model->name() +
                     "'; give a campaign of the same model (or --robustness-samples 0)");
  }
  if (is_paper_model(cfg) && cfg.model->ny() != static_cast<int>(kPaperChannels))
    throw BadInput("--config " + o.config.string() + ": model 'qtw' with " + std::to_string(cfg.model->ny()) +
                   " outputs; the paper's tables have " + std::to_string(kPaperChannels));
  return cfg;
}

// Fills in the options' defaults and checks the programs and files the run needs.
Options prepared(const Options& o_in) {
  Options o = o_in;
  if (o.figures_dir.empty())
    o.figures_dir = (o.out_doc.has_parent_path() ? o.out_doc.parent_path() : fs::path(".")) / "figures";
  fs::create_directories(o.work);
  fs::create_directories(o.figures_dir);
  o.work = fs::absolute(o.work);
  o.bin_dir = fs::absolute(o.bin_dir);
  if (!fs::exists(o.bin_dir / "tsmpc-launch")) throw Failure((o.bin_dir / "tsmpc-launch").string() + ": not found");
  if (!fs::exists(o.compose)) throw Failure(o.compose.string() + ": not found (run from the repository root)");
  return o;
}

// Copies plot_compare's overlays to the report's figures: Figures 3-4 of the paper's report, or
// <scenario>-outputs.png, <scenario>-controls.png of a study report.
std::vector<fs::path> copy_figures(const Options& o, const control::SystemConfig& cfg, const fs::path& plot_dir) {
  const bool paper = is_paper_model(cfg);
  const std::string stem = cfg.scenario.name;
  std::vector<fs::path> figures;
  for (const auto& [src, dst] : {std::pair{"compare_outputs.png", paper ? "fig3-outputs.png" : stem + "-outputs.png"},
                                 std::pair{"compare_controls.png", paper ? "fig4-controls.png" : stem + "-controls.png"}}) {
    const fs::path from = plot_dir / src, to = o.figures_dir / dst;
    if (!fs::exists(from)) throw Failure(from.string() + ": plot_compare did not write it");
    fs::copy_file(from, to, fs::copy_options::overwrite_existing);
    figures.push_back(to);
  }
  return figures;
}

int run_pipeline(const Options& o, const control::SystemConfig& cfg) {
  // 1. tune; 2. run on the distributed system, analyse; 3. figures
  const Tunings t = tune(o, cfg);
  std::array<Experiment, kRuns> ex = experiments(o, cfg, t);
  // The certificates (seconds per tuning with many vertices) are computed while the runs go: they
  // depend on the tunings only.
  std::vector<std::pair<std::string, control::TuningSet>> tunings;
  for (const auto& e : ex) tunings.emplace_back(e.label, e.tuning);
  auto certified = std::async(std::launch::async, [&o, &cfg, tunings] { return certificates(o, cfg, tunings); });
  for (auto& e : ex) run_distributed(o, cfg, e);
  const std::vector<tuning::CertifyResult> certs = certified.get();
  for (std::size_t k = 0; k < ex.size(); ++k) ex[k].certificate = certs[k];
  const fs::path plot_dir = compare_and_plot(o, ex);
  // 4. the robustness campaign, in-process
  std::optional<RobustnessSection> robust;
  if (o.robustness_samples > 0) {
    info(o, "robustness: campaign " + o.robustness_campaign.string() + ", " + std::to_string(o.robustness_samples) +
                " samples per tuning");
    robust = robustness_section({o.robustness_campaign, o.robustness_samples, o.pso_threads, o.work / "robustness.db",
                                 o.quiet, is_paper_model(cfg)});
  }
  Inputs in{&o, &cfg, &t.ana, &t.fixed, &t.pso, &ex, copy_figures(o, cfg, plot_dir), t.ana_wall, t.fixed.wall_time_s,
            t.pso_wall, robust ? &*robust : nullptr};
  if (is_paper_model(cfg))
    write_report(in);
  else
    write_study_report(in);
  info(o, "wrote " + o.out_doc.string() + " and " + in.figures[0].string() + ", " + in.figures[1].string());
  return to_int(ExitCode::ok);
}

}  // namespace

int run(const Options& o_in) {
  control::SystemConfig cfg;
  try {
    cfg = checked_inputs(o_in);
  } catch (const control::ConfigError& e) {
    std::fprintf(stderr, "tsmpc-reproduce: error: %s\n", e.what());
    return to_int(ExitCode::bad_input);
  } catch (const BadInput& e) {
    std::fprintf(stderr, "tsmpc-reproduce: error: %s\n", e.what());
    return to_int(ExitCode::bad_input);
  }
  try {
    return run_pipeline(prepared(o_in), cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-reproduce: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
}

}  // namespace tsmpc::reproduce
