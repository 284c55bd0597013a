// tsmpc-analyze: performance indexes, loop health and plots of recorded runs.
//   report RUN.db [--run ID] [--out DIR]      Markdown on stdout; CSV, JSON, PNGs into DIR
//   compare A.db B.db ... [--run ID] [--out DIR]  indexes side by side, better value marked
//   export RUN.db --csv DIR                   every table as CSV
//   simulate CONFIG.yaml --db OUT.db [--run ID] [--tuning FILE]
//                                             records the in-process closed loop (for analysis
//                                             without the distributed system)
// Exit codes: 0 ok (also for an incomplete run, with a warning), 1 usage, 2 cannot read the input
// (missing file, not a run database, other schema version), 3 nothing to analyse (empty database,
// unknown run, no samples), 4 an output could not be written (e.g. gnuplot failed).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "analysis/analysis.hpp"

namespace fs = std::filesystem;
namespace an = tsmpc::analysis;
namespace rec = tsmpc::recording;

namespace {

struct Failure {
  int code;
  std::string message;
};

rec::RunReader open_reader(const fs::path& db) {
  std::error_code ec;
  if (!fs::exists(db, ec)) throw Failure{2, db.string() + ": no such file"};
  if (fs::is_directory(db, ec)) throw Failure{2, db.string() + ": is a directory, not a run database"};
  try {
    return rec::RunReader(db);
  } catch (const rec::SchemaVersionError& e) {
    throw Failure{2, std::string(e.what()) + "; refusing to analyse it"};
  } catch (const std::exception& e) {
    throw Failure{2, db.string() + ": cannot read as a run database: " + e.what()};
  }
}

an::RunReport analyze(const rec::RunReader& reader, const std::string& run) {
  try {
    return an::analyze_run(reader, run);
  } catch (const an::AnalysisError& e) {
    throw Failure{3, e.what()};
  }
}

// An output directory must not be an input database (or inside its name), and no file we write
// may be one of them.
void check_outputs(const fs::path& dir, const std::vector<std::string>& names, const std::vector<fs::path>& inputs) {
  try {
    an::ensure_not_input(dir, inputs);
    for (const auto& n : names) an::ensure_not_input(dir / n, inputs);
  } catch (const std::invalid_argument& e) {
    throw Failure{1, e.what()};
  }
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw Failure{1, dir.string() + ": exists and is not a directory"};
}

void warn(const std::string& w) { std::fprintf(stderr, "tsmpc-analyze: warning: %s\n", w.c_str()); }

const std::vector<std::string> kReportFiles{"report.md",    "indexes.csv",     "health.csv",
                                            "report.json",  "outputs.png",     "controls.png",
                                            "memberships.png", "local_vs_blended.png", "solve_times.png"};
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
  int rc = 0;
  try {
    fs::create_directories(dir);
    std::ofstream(dir / "report.md") << md.str();
    an::write_indexes_csv(dir / "indexes.csv", rep);
    an::write_health_csv(dir / "health.csv", rep);
    an::write_json(dir / "report.json", rep);
  } catch (const std::exception& e) {
    throw Failure{4, e.what()};
  }
  try {
    an::plot_report(rep, dir, {width, height, "gnuplot"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: plots not written: %s\n", e.what());
    rc = 4;
  }
  std::fprintf(stderr, "tsmpc-analyze: report of run %s written to %s\n", rep.info.run_id.c_str(), dir.c_str());
  return rc;
}

int cmd_compare(const std::vector<std::string>& dbs, const std::string& run, std::string out, int width, int height) {
  if (dbs.size() < 2) throw Failure{1, "compare needs at least two run databases"};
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
  int rc = 0;
  try {
    fs::create_directories(dir);
    std::ofstream(dir / "compare.md") << md.str();
    an::write_compare_csv(dir / "compare.csv", cmp);
    an::write_compare_json(dir / "compare.json", cmp);
  } catch (const std::exception& e) {
    throw Failure{4, e.what()};
  }
  try {
    an::plot_compare(reps, cmp.labels, dir, {width, height, "gnuplot"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: plots not written: %s\n", e.what());
    rc = 4;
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
    throw Failure{4, e.what()};
  }
  for (const auto& f : files) std::cout << f.string() << "\n";
  return 0;
}

int cmd_simulate(const std::string& config, const std::string& tuning, const fs::path& db, std::string run) {
  namespace ctl = tsmpc::control;
  ctl::SystemConfig cfg;
  try {
    cfg = ctl::load_system_config(config);
    if (!tuning.empty()) cfg.tuning = ctl::load_tuning_file(tuning);
  } catch (const std::exception& e) {
    throw Failure{2, e.what()};
  }
  if (run.empty()) run = "sim-" + cfg.scenario.name + "-" + cfg.tuning.method;
  const ctl::ClosedLoopResult res = ctl::run_closed_loop(cfg, cfg.tuning);
  try {
    rec::RunWriter w(db);
    an::record_closed_loop(res, cfg, w, run, an::default_controller_ids(cfg.tuning));
  } catch (const rec::SchemaVersionError& e) {
    throw Failure{2, e.what()};
  } catch (const std::exception& e) {
    throw Failure{4, db.string() + ": " + e.what()};
  }
  std::fprintf(stderr, "tsmpc-analyze: recorded run %s (%zu steps) into %s\n", run.c_str(), res.steps.size(),
               db.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tsmpc-analyze: performance indexes, loop health and plots of recorded TSMPC runs"};
  app.require_subcommand(1);
  int width = 1000, height = 750;
  app.add_option("--width", width, "PNG width in pixels")->check(CLI::Range(200, 8000));
  app.add_option("--height", height, "PNG height in pixels")->check(CLI::Range(200, 8000));

  std::string r_db, r_run, r_out;
  auto* report = app.add_subcommand("report", "indexes and health of one run (Markdown on stdout; CSV, JSON, PNG into --out)");
  report->add_option("db", r_db, "run database")->required();
  report->add_option("--run", r_run, "run id (default: the last run)");
  report->add_option("--out", r_out, "output directory (default: ./analysis-<run_id>)");

  std::vector<std::string> c_dbs;
  std::string c_run, c_out;
  auto* compare = app.add_subcommand("compare", "the indexes of several runs side by side, better value marked with *");
  compare->add_option("dbs", c_dbs, "run databases (the last run of each, or --run)")->required();
  compare->add_option("--run", c_run, "run id to take from every database (default: the last run of each)");
  compare->add_option("--out", c_out, "output directory (default: ./analysis-compare)");

  std::string e_db, e_dir;
  auto* exp = app.add_subcommand("export", "every table as CSV");
  exp->add_option("db", e_db, "run database")->required();
  exp->add_option("--csv", e_dir, "output directory")->required();

  std::string s_cfg, s_tuning, s_db, s_run;
  auto* sim = app.add_subcommand("simulate", "run the in-process closed loop and record it as a run");
  sim->add_option("config", s_cfg, "system configuration (YAML)")->required();
  sim->add_option("--db", s_db, "run database to append to (created if missing)")->required();
  sim->add_option("--run", s_run, "run id (default: sim-<scenario>-<method>)");
  sim->add_option("--tuning", s_tuning, "tuning file (overrides the configuration's tuning)");

  CLI11_PARSE(app, argc, argv);
  try {
    if (report->parsed()) return cmd_report(r_db, r_run, r_out, width, height);
    if (compare->parsed()) return cmd_compare(c_dbs, c_run, c_out, width, height);
    if (exp->parsed()) return cmd_export(e_db, e_dir);
    if (sim->parsed()) return cmd_simulate(s_cfg, s_tuning, s_db, s_run);
  } catch (const Failure& f) {
    std::fprintf(stderr, "tsmpc-analyze: error: %s\n", f.message.c_str());
    return f.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-analyze: error: %s\n", e.what());
    return 4;
  }
  return 1;
}
