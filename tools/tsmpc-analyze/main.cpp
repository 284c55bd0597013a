// tsmpc-analyze: performance indexes, loop health and plots of recorded runs.
//   report RUN.db [--run ID] [--out DIR]      Markdown on stdout; CSV, JSON, PNGs into DIR
//   compare A.db B.db ... [--run ID] [--out DIR]  indexes side by side, better value marked
//   export RUN.db --csv DIR                   every table as CSV
//   export RUN.db --format mcap --out FILE [--run ID]
//                                             the runs as MCAP (one channel per DDS topic, omgidl
//                                             schemas, CDR messages) for Foxglove and MCAP readers
//   simulate CONFIG.yaml --db OUT.db [--run ID] [--tuning FILE]
//                                             records the in-process closed loop (for analysis
//                                             without the distributed system)
//   campaign CAMPAIGN.db [--out DIR] [--primary INDEX] [--summary]
//                                             statistics, failure rates, survived mismatch and
//                                             verdict of a Monte Carlo campaign; MD, CSV, JSON, PNG
//   merge OUT.db SHARD.db...                  campaign shards into one database (campaign::merge)
// Exit codes (proc/exit_code.hpp): ok (also for an incomplete run, with a warning); bad_input for
// bad options and inputs it cannot read (missing file, not a run or campaign database, other schema
// version, an output onto an input, a merge refused); no_data when there is nothing to analyse
// (empty database, unknown run, no samples, a campaign without runs); output_failed when an output
// could not be written (e.g. gnuplot failed).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "analysis/analysis.hpp"
#include "mcap/export.hpp"
#include "campaign/report.hpp"
#include "proc/exit_code.hpp"

namespace fs = std::filesystem;
namespace an = tsmpc::analysis;
namespace rec = tsmpc::recording;

namespace {

using tsmpc::ExitCode;

struct Failure {
  ExitCode code;
  std::string message;
};

rec::RunReader open_reader(const fs::path& db) {
  std::error_code ec;
  if (!fs::exists(db, ec)) throw Failure{ExitCode::bad_input, db.string() + ": no such file"};
  if (fs::is_directory(db, ec)) throw Failure{ExitCode::bad_input, db.string() + ": is a directory, not a run database"};
  try {
    return rec::RunReader(db);
  } catch (const rec::SchemaVersionError& e) {
    throw Failure{ExitCode::bad_input, std::string(e.what()) + "; refusing to analyse it"};
  } catch (const std::exception& e) {
    const std::string what = e.what();
    throw Failure{ExitCode::bad_input, what.find(db.string()) != std::string::npos
                                           ? what
                                           : db.string() + ": cannot read as a run database: " + what};
  }
}

an::RunReport analyze(const rec::RunReader& reader, const std::string& run) {
  try {
    return an::analyze_run(reader, run);
  } catch (const an::AnalysisError& e) {
    throw Failure{ExitCode::no_data, e.what()};
  }
}

// An output directory must not be an input database (or inside its name), and no file we write
// may be one of them.
void check_outputs(const fs::path& dir, const std::vector<std::string>& names, const std::vector<fs::path>& inputs) {
  try {
    an::ensure_not_input(dir, inputs);
    for (const auto& n : names) an::ensure_not_input(dir / n, inputs);
  } catch (const std::invalid_argument& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw Failure{ExitCode::bad_input, dir.string() + ": exists and is not a directory"};
}

void warn(const std::string& w) { std::fprintf(stderr, "tsmpc-analyze: warning: %s\n", w.c_str()); }

const std::vector<std::string> kReportFiles{"report.md",    "indexes.csv",     "health.csv",
                                            "report.json",  "outputs.png",     "controls.png",
                                            "memberships.png", "local_vs_blended.png", "solve_times.png",
                                            "disturbance.png"};
const std::vector<std::string> kCompareFiles{"compare.md", "compare.csv", "compare.json", "compare_outputs.png",
                                             "compare_controls.png"};

int cmd_report(const fs::path& db, const std::string& run, std::string out, int width, int height) {
  auto reader = open_reader(db);
  const an::RunReport rep = analyze(reader, run);
  const fs::path dir = out.empty() ? fs::path("analysis-" + rep.info.run_id) : fs::path(out);
  check_outputs(dir, kReportFiles, {db});
  for (const auto& w : rep.warnings) warn(w);
  std::ostringstream md;
  an::write_markdown(md, rep);
  std::cout << md.str() << std::flush;
  int rc = to_int(ExitCode::ok);
  try {
    fs::create_directories(dir);
    std::ofstream(dir / "report.md") << md.str();
    an::write_indexes_csv(dir / "indexes.csv", rep);
    an::write_health_csv(dir / "health.csv", rep);
    an::write_json(dir / "report.json", rep);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::output_failed, e.what()};
  }
  try {
    an::plot_report(rep, dir, {width, height, "gnuplot"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: plots not written: %s\n", e.what());
    rc = to_int(ExitCode::output_failed);
  }
  std::fprintf(stderr, "tsmpc-analyze: report of run %s written to %s\n", rep.info.run_id.c_str(), dir.c_str());
  return rc;
}

int cmd_compare(const std::vector<std::string>& dbs, const std::string& run, std::string out, int width, int height) {
  if (dbs.size() < 2) throw Failure{ExitCode::bad_input, "compare needs at least two run databases"};
  std::vector<fs::path> inputs(dbs.begin(), dbs.end());
  std::vector<an::RunReport> reps;
  for (const auto& db : inputs) {
    auto reader = open_reader(db);
    reps.push_back(analyze(reader, run));
  }
  const fs::path dir = out.empty() ? fs::path("analysis-compare") : fs::path(out);
  check_outputs(dir, kCompareFiles, inputs);
  for (const auto& r : reps)
    for (const auto& w : r.warnings) warn(r.file.string() + ": " + w);
  const an::Comparison cmp = an::compare_runs(reps);
  std::ostringstream md;
  an::write_markdown(md, cmp, reps);
  std::cout << md.str() << std::flush;
  int rc = to_int(ExitCode::ok);
  try {
    fs::create_directories(dir);
    std::ofstream(dir / "compare.md") << md.str();
    an::write_compare_csv(dir / "compare.csv", cmp);
    an::write_compare_json(dir / "compare.json", cmp);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::output_failed, e.what()};
  }
  try {
    an::plot_compare(reps, cmp.labels, dir, {width, height, "gnuplot"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: plots not written: %s\n", e.what());
    rc = to_int(ExitCode::output_failed);
  }
  std::fprintf(stderr, "tsmpc-analyze: comparison of %zu runs written to %s\n", reps.size(), dir.c_str());
  return rc;
}

int cmd_export(const fs::path& db, const fs::path& dir) {
  auto reader = open_reader(db);
  std::vector<std::string> names;
  for (const char* t : {"runs", "plant_state", "membership", "local_control", "command", "controller_config",
                        "events", "meta"})
    names.push_back(std::string(t) + ".csv");
  check_outputs(dir, names, {db});
  if (reader.empty()) warn(db.string() + ": no runs recorded; exporting the empty tables");
  for (const auto& id : reader.incomplete_runs()) warn(rec::incomplete_run_warning(id));
  std::vector<fs::path> files;
  try {
    files = reader.export_csv(dir);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::output_failed, e.what()};
  }
  for (const auto& f : files) std::cout << f.string() << "\n";
  return to_int(ExitCode::ok);
}

// MCAP (common/mcap/export.hpp): every run, or --run, as the DDS samples it recorded.
int cmd_export_mcap(const fs::path& db, const fs::path& out, const std::string& run) {
  auto reader = open_reader(db);
  try {
    an::ensure_not_input(out, {db});
  } catch (const std::invalid_argument& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  if (reader.empty()) throw Failure{ExitCode::no_data, db.string() + ": no runs recorded"};
  if (!run.empty() && !reader.find_run(run)) {
    std::string ids;
    for (const auto& r : reader.runs()) ids += (ids.empty() ? "" : ", ") + r.run_id;
    throw Failure{ExitCode::no_data, db.string() + ": no run '" + run + "' (runs: " + ids + ")"};
  }
  for (const auto& id : reader.incomplete_runs())
    if (run.empty() || id == run) warn(rec::incomplete_run_warning(id));
  tsmpc::mcap::ExportStats st;
  try {
    st = tsmpc::mcap::export_mcap(reader, run.empty() ? std::vector<std::string>{} : std::vector<std::string>{run}, out);
  } catch (const tsmpc::mcap::InputError& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  } catch (const std::exception& e) {
    throw Failure{ExitCode::output_failed, e.what()};
  }
  for (const auto& why : st.left_out) warn("not exported: " + why);
  std::size_t n = 0;
  for (const auto& [topic, k] : st.messages) n += k;
  std::fprintf(stderr, "tsmpc-analyze: %zu run%s, %zu messages (%zu with recorded times), %u zstd chunks "
                       "(%llu -> %llu bytes) written to %s\n",
               st.runs, st.runs == 1 ? "" : "s", n, st.recorded_times, st.file.chunks,
               static_cast<unsigned long long>(st.file.uncompressed_bytes),
               static_cast<unsigned long long>(st.file.compressed_bytes), out.c_str());
  std::cout << out.string() << "\n";
  return to_int(ExitCode::ok);
}

int cmd_simulate(const std::string& config, const std::string& tuning, const fs::path& db, std::string run) {
  namespace ctl = tsmpc::control;
  ctl::SystemConfig cfg;
  try {
    cfg = ctl::load_system_config(config);
    if (!tuning.empty()) cfg.tuning = ctl::load_tuning_file(tuning, cfg);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  if (run.empty()) run = "sim-" + cfg.scenario.name + "-" + cfg.tuning.method;
  if (std::error_code ec; fs::exists(db, ec)) {
    const auto reader = open_reader(db);
    if (reader.find_run(run))
      throw Failure{ExitCode::bad_input, db.string() + " already holds run '" + run + "': give another --run"};
  }
  const ctl::ClosedLoopResult res = ctl::run_closed_loop(cfg, cfg.tuning);
  try {
    rec::RunWriter w(db, {.one_transaction = true});  // all of the run or nothing
    an::record_closed_loop(res, cfg, w, run, an::default_controller_ids(cfg.tuning));
    if (const auto st = w.stats(); st.rows_failed > 0) throw std::runtime_error(w.last_error());
  } catch (const rec::SchemaVersionError& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  } catch (const std::exception& e) {
    throw Failure{ExitCode::output_failed, db.string() + ": " + e.what()};
  }
  std::fprintf(stderr, "tsmpc-analyze: recorded run %s (%zu steps) into %s\n", run.c_str(), res.steps.size(),
               db.c_str());
  return to_int(ExitCode::ok);
}

namespace cp = tsmpc::campaign;

cp::CampaignReader open_campaign(const fs::path& db) {
  std::error_code ec;
  if (!fs::exists(db, ec)) throw Failure{ExitCode::bad_input, db.string() + ": no such file"};
  if (fs::is_directory(db, ec)) throw Failure{ExitCode::bad_input, db.string() + ": is a directory, not a campaign database"};
  try {
    return cp::CampaignReader(db);
  } catch (const std::exception& e) {
    const std::string what = e.what();
    throw Failure{ExitCode::bad_input, what.find(db.string()) != std::string::npos
                         ? what
                         : db.string() + ": cannot read as a campaign database: " + what};
  }
}

const std::vector<std::string> kCampaignFiles{"campaign.md", "indexes.csv", "failures.csv", "mismatch.csv",
                                              "campaign.json"};

int cmd_campaign(const fs::path& db, const std::string& out, const std::string& primary, bool summary, int width,
                 int height) {
  const auto reader = open_campaign(db);
  cp::ReportOptions ro;
  try {
    ro.primary = cp::parse_index_id(primary, reader.model());  // the channels are the campaign's model's
  } catch (const std::invalid_argument& e) {
    throw Failure{ExitCode::bad_input, std::string("--primary: ") + e.what()};
  }
  cp::CampaignReport rep;
  try {
    rep = cp::analyze_campaign(reader, ro);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::no_data, e.what()};
  }
  const fs::path dir = out.empty() ? fs::path("analysis-" + db.stem().string()) : fs::path(out);
  std::vector<std::string> names = kCampaignFiles;
  for (const auto& f : cp::plot_files(rep)) names.push_back(f);
  check_outputs(dir, names, {db});
  for (const auto& w : rep.warnings) warn(w);
  std::ostringstream md;
  cp::write_markdown(md, rep);
  if (summary)
    cp::write_summary_markdown(std::cout, rep);
  else
    std::cout << md.str();
  std::cout << std::flush;
  try {
    fs::create_directories(dir);
    std::ofstream(dir / "campaign.md") << md.str();
    cp::write_indexes_csv(dir / "indexes.csv", rep);
    cp::write_failures_csv(dir / "failures.csv", rep);
    cp::write_mismatch_csv(dir / "mismatch.csv", rep);
    cp::write_json(dir / "campaign.json", rep);
  } catch (const std::exception& e) {
    throw Failure{ExitCode::output_failed, e.what()};
  }
  int rc = to_int(ExitCode::ok);
  try {
    cp::plot_campaign(rep, &reader, dir, {width, height, "gnuplot"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: plots not written: %s\n", e.what());
    rc = to_int(ExitCode::output_failed);
  }
  std::fprintf(stderr, "tsmpc-analyze: campaign report of %zu runs (%zu tunings) written to %s\n", rep.runs.size(),
               rep.tunings.size(), dir.c_str());
  return rc;
}

int cmd_merge(const fs::path& out, const std::vector<std::string>& shards) {
  std::vector<fs::path> inputs(shards.begin(), shards.end());
  for (const auto& in : inputs) {
    std::error_code ec;
    if (!fs::exists(in, ec)) throw Failure{ExitCode::bad_input, in.string() + ": no such file"};
    if (fs::is_directory(in, ec)) throw Failure{ExitCode::bad_input, in.string() + ": is a directory, not a campaign database"};
  }
  try {
    an::ensure_not_input(out, inputs);
  } catch (const std::invalid_argument& e) {
    throw Failure{ExitCode::bad_input, e.what()};
  }
  cp::MergeSummary s;
  try {
    s = cp::merge(inputs, out);
  } catch (const std::exception& e) {
    std::string names;
    for (const auto& in : inputs) names += (names.empty() ? "" : ", ") + in.string();
    throw Failure{ExitCode::bad_input, "merge of " + names + " into " + out.string() + " refused: " + e.what()};
  }
  std::printf("merged %lld databases into %s: %lld runs added, %lld already there, %lld trajectory rows\n",
              static_cast<long long>(s.inputs), out.c_str(), static_cast<long long>(s.runs_added),
              static_cast<long long>(s.runs_same), static_cast<long long>(s.trajectory_rows));
  return to_int(ExitCode::ok);
}

// Every option of the subcommands.
struct Cli {
  int width = 1000, height = 750;
  std::string r_db, r_run, r_out;
  std::vector<std::string> c_dbs;
  std::string c_run, c_out;
  std::string e_db, e_dir, e_format = "csv", e_out, e_run;
  std::string s_cfg, s_tuning, s_db, s_run;
  std::string k_db, k_out, k_primary = tsmpc::campaign::kMaxAbsError;
  bool k_summary = false;
  std::string m_out;
  std::vector<std::string> m_in;
  CLI::App *report = nullptr, *compare = nullptr, *exp = nullptr, *sim = nullptr, *camp = nullptr, *mrg = nullptr;
};

void add_subcommands(CLI::App& app, Cli& c) {
  c.report = app.add_subcommand("report", "indexes and health of one run (Markdown on stdout; CSV, JSON, PNG into --out)");
  c.report->add_option("db", c.r_db, "run database")->required();
  c.report->add_option("--run", c.r_run, "run id (default: the last run)");
  c.report->add_option("--out", c.r_out, "output directory (default: ./analysis-<run_id>)");

  c.compare = app.add_subcommand("compare", "the indexes of several runs side by side, better value marked with *");
  c.compare->add_option("dbs", c.c_dbs, "run databases (the last run of each, or --run)")->required();
  c.compare->add_option("--run", c.c_run, "run id to take from every database (default: the last run of each)");
  c.compare->add_option("--out", c.c_out, "output directory (default: ./analysis-compare)");

  c.exp = app.add_subcommand("export", "every table as CSV, or the runs as MCAP");
  c.exp->add_option("db", c.e_db, "run database")->required();
  c.exp->add_option("--csv", c.e_dir, "output directory (--format csv)");
  c.exp->add_option("--format", c.e_format, "csv or mcap")->capture_default_str();
  c.exp->add_option("--out", c.e_out, "output file (--format mcap)");
  c.exp->add_option("--run", c.e_run, "run id (--format mcap; default: every run)");

  c.sim = app.add_subcommand("simulate", "run the in-process closed loop and record it as a run");
  c.sim->add_option("config", c.s_cfg, "system configuration (YAML)")->required();
  c.sim->add_option("--db", c.s_db, "run database to append to (created if missing)")->required();
  c.sim->add_option("--run", c.s_run, "run id (default: sim-<scenario>-<method>)");
  c.sim->add_option("--tuning", c.s_tuning, "tuning file (overrides the configuration's tuning)");

  c.camp = app.add_subcommand("campaign", "statistics, failure rates and verdict of a Monte Carlo campaign "
                                          "(Markdown on stdout; CSV, JSON, PNG into --out)");
  c.camp->add_option("db", c.k_db, "campaign database (tsmpc-campaign run)")->required();
  c.camp->add_option("--out", c.k_out, "output directory (default: ./analysis-<database stem>)");
  c.camp->add_option("--primary", c.k_primary, "index the verdict and the worst run use: max_abs_error or INDEX.CHANNEL, "
                                               "CHANNEL an output's name for RT ST OV SE, an input's for VARU CSE CEE "
                                               "(e.g. ST.theta)")->capture_default_str();
  c.camp->add_flag("--summary", c.k_summary, "print only the per-tuning table and the verdict (campaign.md has everything)");

  c.mrg = app.add_subcommand("merge", "merge campaign databases (the shards of one campaign) into one");
  c.mrg->add_option("out", c.m_out, "output campaign database (created, or added to when it is of the same campaign)")
      ->required();
  c.mrg->add_option("shards", c.m_in, "input campaign databases")->required();
}

int dispatch(const Cli& c) {
  if (c.report->parsed()) return cmd_report(c.r_db, c.r_run, c.r_out, c.width, c.height);
  if (c.compare->parsed()) return cmd_compare(c.c_dbs, c.c_run, c.c_out, c.width, c.height);
  if (c.exp->parsed() && c.e_format != "csv" && c.e_format != "mcap")
    throw Failure{ExitCode::bad_input, "export --format " + c.e_format + ": not csv or mcap"};
  if (c.exp->parsed() && c.e_format == "mcap") {
    if (c.e_out.empty()) throw Failure{ExitCode::bad_input, "export --format mcap needs --out FILE"};
    return cmd_export_mcap(c.e_db, c.e_out, c.e_run);
  }
  if (c.exp->parsed()) {
    if (c.e_dir.empty()) throw Failure{ExitCode::bad_input, "export --format csv needs --csv DIR"};
    return cmd_export(c.e_db, c.e_dir);
  }
  if (c.sim->parsed()) return cmd_simulate(c.s_cfg, c.s_tuning, c.s_db, c.s_run);
  if (c.camp->parsed()) return cmd_campaign(c.k_db, c.k_out, c.k_primary, c.k_summary, c.width, c.height);
  if (c.mrg->parsed()) return cmd_merge(c.m_out, c.m_in);
  return to_int(ExitCode::bad_input);  // no subcommand
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tsmpc-analyze: performance indexes, loop health and plots of recorded TSMPC runs"};
  app.require_subcommand(1);
  Cli c;
  app.add_option("--width", c.width, "PNG width in pixels")->check(CLI::Range(200, 8000));
  app.add_option("--height", c.height, "PNG height in pixels")->check(CLI::Range(200, 8000));
  add_subcommands(app, c);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }
  try {
    return dispatch(c);
  } catch (const Failure& f) {
    std::fprintf(stderr, "tsmpc-analyze: error: %s\n", f.message.c_str());
    return to_int(f.code);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
}
