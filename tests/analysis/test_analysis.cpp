// Recorded-run analysis on a real short recording: the in-process closed loop of the default
// scenario, written with record_closed_loop into a temporary run database.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>

#include "analysis/analysis.hpp"
#include "proc/exit_code.hpp"
#include "recording/run_config.hpp"
#include "tuning/certify.hpp"

namespace fs = std::filesystem;
namespace an = tsmpc::analysis;
namespace ctl = tsmpc::control;
namespace rec = tsmpc::recording;

namespace {

// The quad-tilt-wing's channels: its outputs phi, theta, psi paired with its inputs u1..u3.
constexpr int kChannels = 3;

const std::string kConfig = std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml";

struct LoopRun {
  ctl::SystemConfig cfg;
  ctl::ClosedLoopResult result;
};

LoopRun make_run(double lambda) {
  LoopRun r{ctl::load_system_config(kConfig), {}};
  for (auto& t : r.cfg.tuning.regions) t.lambda.setConstant(lambda);
  r.result = ctl::run_closed_loop(r.cfg, r.cfg.tuning);
  return r;
}

const LoopRun& run_lambda1() {
  static const LoopRun r = make_run(1.0);
  return r;
}
const LoopRun& run_lambda01() {
  static const LoopRun r = make_run(0.1);
  return r;
}

// A unique temporary directory per test, removed at the end.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            ("tsmpc-analysis-" + std::string(info ? info->name() : "x") + "-" + std::to_string(::getpid()) + "-" +
             std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

fs::path record(const fs::path& db, const LoopRun& run, const std::string& id, bool end = true) {
  rec::RunWriter w(db);
  an::RecordOptions o;
  o.end_run = end;
  an::record_closed_loop(run.result, run.cfg, w, id, an::default_controller_ids(run.cfg.tuning), o);
  return db;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::vector<std::string> lines(const fs::path& p) {
  std::ifstream f(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(f, l);) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    out.push_back(l);
  }
  return out;
}

std::vector<double> output(const ctl::ClosedLoopResult& r, int i) {
  std::vector<double> y;
  for (const auto& s : r.steps) y.push_back(s.x[2 * i]);
  return y;
}
std::vector<double> input(const ctl::ClosedLoopResult& r, int i) {
  std::vector<double> u;
  for (const auto& s : r.steps) u.push_back(s.blend.u[i]);
  return u;
}

void expect_same(double a, double b) {
  if (std::isnan(b)) {
    EXPECT_TRUE(std::isnan(a));
  } else {
    EXPECT_NEAR(a, b, 1e-12 * (1 + std::abs(b)));
  }
}

struct Png {
  bool signature = false;
  std::uint32_t width = 0, height = 0;
  std::uintmax_t size = 0;
};

Png read_png(const fs::path& p) {
  Png png;
  const std::string b = read_bytes(p);
  png.size = b.size();
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() < 24) return png;
  png.signature = std::equal(sig, sig + 8, reinterpret_cast<const unsigned char*>(b.data()));
  if (b.compare(12, 4, "IHDR") != 0) return png;
  auto be32 = [&](std::size_t o) {
    const auto* u = reinterpret_cast<const unsigned char*>(b.data()) + o;
    return (std::uint32_t(u[0]) << 24) | (std::uint32_t(u[1]) << 16) | (std::uint32_t(u[2]) << 8) | u[3];
  };
  png.width = be32(16);
  png.height = be32(20);
  return png;
}

// Runs the tool, stdout and stderr into files; returns the exit status.
struct ToolRun {
  int rc;
  std::string out, err;
};
ToolRun tool(const TempDir& tmp, const std::string& args) {
  const fs::path o = tmp.path() / "tool.out", e = tmp.path() / "tool.err";
  const std::string cmd = std::string("'") + TSMPC_ANALYZE_EXE + "' " + args + " >'" + o.string() + "' 2>'" +
                          e.string() + "'";
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, read_bytes(o), read_bytes(e)};
}

}  // namespace

TEST(Analysis, ReportIndexesEqualDirectMetrics) {
  TempDir tmp;
  const LoopRun& run = run_lambda1();
  const fs::path db = record(tmp.path() / "run.db", run, "r1");
  rec::RunReader reader(db);
  const an::RunReport rep = an::analyze_run(reader, "r1");
  ASSERT_EQ(rep.steps, static_cast<std::int64_t>(run.result.steps.size()));
  EXPECT_TRUE(rep.complete);
  EXPECT_TRUE(rep.warnings.empty()) << rep.warnings.front();
  EXPECT_DOUBLE_EQ(rep.Ts, run.cfg.scenario.Ts);
  ASSERT_TRUE(rep.sdi_available) << rep.sdi_note;

  std::vector<double> rho;
  for (const auto& t : run.cfg.tuning.regions) rho.push_back(an::closed_loop_spectral_radius(run.cfg, t));
  const double sdi = tsmpc::metrics::stability_degree_index(rho);
  EXPECT_NEAR(rep.sdi, sdi, 1e-12);

  for (int i = 0; i < kChannels; ++i) {
    const auto y = output(run.result, i);
    const double r = run.result.steps.back().y_des[i];
    const auto st = tsmpc::metrics::step_indexes(y, run.cfg.scenario.Ts, y.front(), r);
    const auto ci = tsmpc::metrics::control_indexes(input(run.result, i), run.cfg.scenario.Ts, run.cfg.scenario.u_prev0[i]);
    const auto& c = rep.channels[i];
    SCOPED_TRACE(c.output);
    expect_same(c.rt, st.rise_time);
    expect_same(c.st, st.settling_time);
    expect_same(c.ov, st.overshoot_pct);
    expect_same(c.se, st.static_error);
    expect_same(c.varu, ci.varu);
    expect_same(c.cse, ci.cse);
    expect_same(c.cee, ci.cee);
    EXPECT_NEAR(c.sdi, sdi, 1e-12);
  }
  for (const auto& h : rep.regions) {
    EXPECT_EQ(h.solve_us.n, run.result.steps.size());
    EXPECT_EQ(h.controller_ids.size(), 1u);
  }
  EXPECT_EQ(rep.deadline_misses, 0);
  EXPECT_EQ(rep.controller_changes, 0);

  // Markdown, CSV and JSON with the three channels.
  std::ostringstream md;
  an::write_markdown(md, rep);
  for (const char* ch : {"| phi | u1 |", "| theta | u2 |", "| psi | u3 |"}) EXPECT_NE(md.str().find(ch), std::string::npos) << ch;
  EXPECT_EQ(md.str().find("WARNING"), std::string::npos);
  // The blended-loop certificate next to SDI: the verdict of the library for the same tunings.
  ASSERT_TRUE(rep.certificate_available) << rep.certificate;
  {
    tsmpc::tuning::CertifySettings cs;
    cs.bisect = false;
    cs.stop_at_first = true;
    const auto c = tsmpc::tuning::certify(tsmpc::tuning::blended_loop(run.cfg, run.cfg.tuning), cs);
    EXPECT_EQ(rep.certified, c.certified);
    EXPECT_EQ(rep.certificate, c.verdict);
  }
  EXPECT_NE(md.str().find("Blended-loop stability certificate"), std::string::npos);
  EXPECT_NE(md.str().find(rep.certificate), std::string::npos);
  an::write_indexes_csv(tmp.path() / "indexes.csv", rep);
  const auto csv = lines(tmp.path() / "indexes.csv");
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_EQ(csv[0].rfind("channel,output,input,y0,r,RT,ST,OV,SE,SDI,VARU,CSE,CEE", 0), 0u);
  an::write_json(tmp.path() / "report.json", rep);
  const auto j = nlohmann::json::parse(read_bytes(tmp.path() / "report.json"));
  ASSERT_EQ(j["channels"].size(), 3u);
  EXPECT_EQ(j["certificate"]["verdict"].get<std::string>(), rep.certificate);
  EXPECT_EQ(j["certificate"]["certified"].get<bool>(), rep.certified);
  for (int i = 0; i < 3; ++i) {
    const auto& c = rep.channels[i];
    if (std::isfinite(c.rt)) {
      EXPECT_DOUBLE_EQ(j["channels"][i]["RT"].get<double>(), c.rt);
    }
    if (std::isfinite(c.st)) {
      EXPECT_DOUBLE_EQ(j["channels"][i]["ST"].get<double>(), c.st);
    }
    EXPECT_DOUBLE_EQ(j["channels"][i]["OV"].get<double>(), c.ov);
    EXPECT_DOUBLE_EQ(j["channels"][i]["SE"].get<double>(), c.se);
  }
  EXPECT_TRUE(j["complete"].get<bool>());
}

TEST(Analysis, ToolReportWritesEveryFileAndLeavesTheInputUnchanged) {
  TempDir tmp;
  const fs::path db = record(tmp.path() / "run.db", run_lambda1(), "r1");
  const std::string before = read_bytes(db);
  const fs::path out = tmp.path() / "out";
  const auto t = tool(tmp, "--width 640 --height 480 report '" + db.string() + "' --out '" + out.string() + "'");
  ASSERT_EQ(t.rc, 0) << t.err;
  EXPECT_NE(t.out.find("| phi | u1 |"), std::string::npos) << t.out;
  for (const char* f : {"report.md", "indexes.csv", "health.csv", "report.json"})
    EXPECT_GT(fs::file_size(out / f), 0u) << f;
  for (const char* f : {"outputs.png", "controls.png", "memberships.png", "local_vs_blended.png", "solve_times.png"}) {
    const Png p = read_png(out / f);
    SCOPED_TRACE(f);
    EXPECT_GT(p.size, 1000u);
    EXPECT_TRUE(p.signature);
    EXPECT_EQ(p.width, 640u);
    EXPECT_EQ(p.height, 480u);
  }
  EXPECT_EQ(read_bytes(db), before);  // the input database's bytes are unchanged
  // Output onto the input is refused.
  const auto bad = tool(tmp, "report '" + db.string() + "' --out '" + db.string() + "'");
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.err.find("input database"), std::string::npos) << bad.err;
  EXPECT_EQ(read_bytes(db), before);
}

TEST(Analysis, LibraryPlotsHaveTheRequestedSize) {
  TempDir tmp;
  const fs::path db = record(tmp.path() / "run.db", run_lambda1(), "r1");
  rec::RunReader reader(db);
  const auto rep = an::analyze_run(reader);
  an::PlotOptions o;
  o.width = 800;
  o.height = 600;
  auto files = an::plot_report(rep, tmp.path() / "plots", o);
  const auto more = an::plot_compare({rep, rep}, {"a", "b"}, tmp.path() / "plots", o);
  files.insert(files.end(), more.begin(), more.end());
  ASSERT_EQ(files.size(), 7u);
  for (const auto& f : files) {
    const Png p = read_png(f);
    SCOPED_TRACE(f.string());
    EXPECT_TRUE(p.signature);
    EXPECT_EQ(p.width, 800u);
    EXPECT_EQ(p.height, 600u);
  }
}

TEST(Analysis, CompareMarksTheBetterValuePerRow) {
  TempDir tmp;
  const fs::path a = record(tmp.path() / "lambda1.db", run_lambda1(), "l1");
  const fs::path b = record(tmp.path() / "lambda01.db", run_lambda01(), "l01");
  std::vector<an::RunReport> reps;
  reps.push_back(an::analyze_run(rec::RunReader(a)));
  reps.push_back(an::analyze_run(rec::RunReader(b)));
  const an::Comparison cmp = an::compare_runs(reps);
  ASSERT_EQ(cmp.rows.size(), 3u * an::kIndexNames.size());
  EXPECT_EQ(cmp.labels[0], "lambda1:l1");
  EXPECT_EQ(cmp.labels[1], "lambda01:l01");

  // Independent values: RT/ST/OV/SE/VARU/CSE/CEE from the closed-loop results, SDI from the gains.
  auto direct = [](const LoopRun& run, int i, const std::string& idx) {
    const auto y = output(run.result, i);
    const double Ts = run.cfg.scenario.Ts;
    const auto st = tsmpc::metrics::step_indexes(y, Ts, y.front(), run.result.steps.back().y_des[i]);
    const auto ci = tsmpc::metrics::control_indexes(input(run.result, i), Ts, 0.0);
    std::vector<double> rho;
    for (const auto& t : run.cfg.tuning.regions) rho.push_back(an::closed_loop_spectral_radius(run.cfg, t));
    if (idx == "RT") return st.rise_time;
    if (idx == "ST") return st.settling_time;
    if (idx == "OV") return st.overshoot_pct;
    if (idx == "SE") return st.static_error;
    if (idx == "SDI") return tsmpc::metrics::stability_degree_index(rho);
    if (idx == "VARU") return ci.varu;
    if (idx == "CSE") return ci.cse;
    return ci.cee;
  };
  int marked = 0;
  for (std::size_t k = 0; k < cmp.rows.size(); ++k) {
    const auto& row = cmp.rows[k];
    const int ch = static_cast<int>(k / an::kIndexNames.size());
    SCOPED_TRACE(row.channel + " " + row.index);
    const double va = direct(run_lambda1(), ch, row.index), vb = direct(run_lambda01(), ch, row.index);
    expect_same(row.values[0], va);
    expect_same(row.values[1], vb);
    const bool lower = row.index != "SDI";
    EXPECT_EQ(an::lower_is_better(row.index), lower);
    if (std::isfinite(va) && std::isfinite(vb) &&
        std::abs(va - vb) > 1e-9 * std::max({1.0, std::abs(va), std::abs(vb)})) {
      EXPECT_EQ(row.best[0], lower ? va < vb : va > vb);
      EXPECT_EQ(row.best[1], lower ? vb < va : vb > va);
      ++marked;
    } else if (std::isfinite(va) != std::isfinite(vb)) {
      EXPECT_EQ(row.best[0], std::isfinite(va));
      EXPECT_EQ(row.best[1], std::isfinite(vb));
    } else {
      EXPECT_FALSE(row.best[0]);
      EXPECT_FALSE(row.best[1]);
    }
  }
  EXPECT_GT(marked, 10);  // the two tunings differ on most rows

  // The Markdown marks the same cells; the tool writes the files and the overlaid plots.
  std::ostringstream md;
  an::write_markdown(md, cmp, reps);
  EXPECT_NE(md.str().find(" *"), std::string::npos);
  const fs::path out = tmp.path() / "cmp";
  const auto t = tool(tmp, "--width 700 --height 500 compare '" + a.string() + "' '" + b.string() + "' --out '" +
                               out.string() + "'");
  ASSERT_EQ(t.rc, 0) << t.err;
  EXPECT_EQ(t.out, md.str());
  for (const char* f : {"compare_outputs.png", "compare_controls.png"}) {
    const Png p = read_png(out / f);
    EXPECT_TRUE(p.signature) << f;
    EXPECT_EQ(p.width, 700u);
    EXPECT_EQ(p.height, 500u);
  }
  const auto j = nlohmann::json::parse(read_bytes(out / "compare.json"));
  ASSERT_EQ(j["rows"].size(), cmp.rows.size());
  for (std::size_t k = 0; k < cmp.rows.size(); ++k)
    EXPECT_EQ(j["rows"][k]["best"].get<std::vector<bool>>(), cmp.rows[k].best);
}

TEST(Analysis, ExportWritesEveryTableWithItsRows) {
  TempDir tmp;
  const LoopRun& run = run_lambda1();
  const fs::path db = record(tmp.path() / "run.db", run, "r1");
  const fs::path dir = tmp.path() / "csv";
  const auto t = tool(tmp, "export '" + db.string() + "' --csv '" + dir.string() + "'");
  ASSERT_EQ(t.rc, 0) << t.err;
  const std::size_t n = run.result.steps.size();
  const std::map<std::string, std::size_t> rows{{"runs", 1},         {"plant_state", n},   {"membership", n},
                                                {"local_control", 4 * n}, {"command", n}, {"controller_config", 4},
                                                {"events", 2}};
  for (const auto& [table, count] : rows) {
    SCOPED_TRACE(table);
    const auto l = lines(dir / (table + ".csv"));
    ASSERT_FALSE(l.empty());
    EXPECT_EQ(l.size() - 1, count);
  }
}

TEST(Analysis, IncompleteRunIsReportedAsIncomplete) {
  TempDir tmp;
  const fs::path db = record(tmp.path() / "run.db", run_lambda1(), "cut", /*end=*/false);
  const auto rep = an::analyze_run(rec::RunReader(db), "cut");
  EXPECT_FALSE(rep.complete);
  ASSERT_FALSE(rep.warnings.empty());
  EXPECT_EQ(rep.warnings.front(), rec::incomplete_run_warning("cut"));
  const auto t = tool(tmp, "report '" + db.string() + "' --out '" + (tmp.path() / "o").string() + "'");
  EXPECT_EQ(t.rc, 0) << t.err;  // reported anyway
  EXPECT_NE(t.err.find(rec::incomplete_run_warning("cut")), std::string::npos) << t.err;
  EXPECT_NE(t.out.find("WARNING"), std::string::npos);
  EXPECT_NE(t.out.find("complete: NO"), std::string::npos);
}

TEST(Analysis, OtherSchemaVersionIsRefused) {
  TempDir tmp;
  const fs::path db = tmp.path() / "future.db";
  {
    sqlite3* h = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(h, "CREATE TABLE runs(run_id TEXT); PRAGMA user_version = 7;", nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(h);
  }
  const std::string before = read_bytes(db);
  EXPECT_THROW(rec::RunReader{db}, rec::SchemaVersionError);
  const auto t = tool(tmp, "report '" + db.string() + "' --out '" + (tmp.path() / "o").string() + "'");
  EXPECT_EQ(t.rc, 2);
  EXPECT_NE(t.err.find("schema version 7 is newer"), std::string::npos) << t.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "o"));
  EXPECT_EQ(read_bytes(db), before);
}

TEST(Analysis, MissingEmptyAndUnknownRunAreClearErrors) {
  TempDir tmp;
  auto t = tool(tmp, "report '" + (tmp.path() / "nope.db").string() + "'");
  EXPECT_EQ(t.rc, 2);
  EXPECT_NE(t.err.find("no such file"), std::string::npos) << t.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "nope.db"));

  const fs::path empty = tmp.path() / "empty.db";
  { rec::RunWriter w(empty); }
  t = tool(tmp, "report '" + empty.string() + "'");
  EXPECT_EQ(t.rc, tsmpc::to_int(tsmpc::ExitCode::no_data));
  EXPECT_NE(t.err.find("no runs recorded"), std::string::npos) << t.err;

  const fs::path db = record(tmp.path() / "run.db", run_lambda1(), "r1");
  EXPECT_THROW(an::analyze_run(rec::RunReader(db), "r9"), an::AnalysisError);
  t = tool(tmp, "report '" + db.string() + "' --run r9");
  EXPECT_EQ(t.rc, tsmpc::to_int(tsmpc::ExitCode::no_data));
  EXPECT_NE(t.err.find("no run 'r9' (runs: r1)"), std::string::npos) << t.err;
}

TEST(Analysis, SdiUnavailableWhenTheConfigCannotBeParsed) {
  TempDir tmp;
  const fs::path db = tmp.path() / "run.db";
  {
    rec::RunWriter w(db);
    LoopRun run = run_lambda1();
    run.cfg.source_text = "vehicle: [not, a, map]";
    an::record_closed_loop(run.result, run.cfg, w, "r1", an::default_controller_ids(run.cfg.tuning));
  }
  const auto rep = an::analyze_run(rec::RunReader(db));
  EXPECT_FALSE(rep.sdi_available);
  EXPECT_TRUE(std::isnan(rep.sdi));
  EXPECT_NE(rep.sdi_note.find("SDI unavailable"), std::string::npos);
  EXPECT_FALSE(rep.certificate_available);
  EXPECT_EQ(rep.certificate.rfind("certificate unavailable: ", 0), 0u) << rep.certificate;
  EXPECT_TRUE(std::isfinite(rep.channels[0].ov));  // the other indexes are still computed
  // Without the configuration there are no bounds: saturation is unknown, not zero.
  for (const auto& c : rep.channels) {
    EXPECT_FALSE(c.saturation.has_value());
    EXPECT_NE(c.note.find("saturation unknown: no input bounds"), std::string::npos) << c.note;
  }
  std::ostringstream md;
  an::write_markdown(md, rep);
  EXPECT_NE(md.str().find("| u1 | n/a | n/a | n/a | n/a | n/a | n/a | n/a |"), std::string::npos) << md.str();
}

TEST(Analysis, ControllerChangesAreRecordedAndCounted) {
  TempDir tmp;
  LoopRun run{ctl::load_system_config(kConfig), {}};
  ctl::ClosedLoopOptions opt;
  opt.steps = 30;
  ctl::RegionTuning t2 = run.cfg.tuning.regions[1];
  t2.lambda.setConstant(0.5);
  opt.changes.push_back({10, t2});
  run.result = ctl::run_closed_loop(run.cfg, run.cfg.tuning, opt);
  const fs::path db = tmp.path() / "run.db";
  {
    rec::RunWriter w(db);
    an::RecordOptions o;
    o.changes = opt.changes;
    an::record_closed_loop(run.result, run.cfg, w, "sw", an::default_controller_ids(run.cfg.tuning), o);
  }
  const auto rep = an::analyze_run(rec::RunReader(db));
  EXPECT_EQ(rep.controller_changes, 1);
  EXPECT_EQ(rep.regions[1].controller_ids.size(), 2u);
  EXPECT_EQ(rep.regions[1].sdi_controller, "manual-r2-s10");
  EXPECT_NEAR(rep.regions[1].spectral_radius, an::closed_loop_spectral_radius(run.cfg, t2), 1e-12);
  // The plan had 100 steps but the config says so too: the 30-step run is complete as recorded.
  EXPECT_EQ(rep.steps, 30);
}

TEST(Analysis, ActuationOfAConsistentRunHasNoMismatch) {
  TempDir tmp;
  const fs::path db = record(tmp.path() / "run.db", run_lambda1(), "r1");
  const auto rep = an::analyze_run(rec::RunReader(db));
  EXPECT_EQ(rep.actuation.checked, rep.steps - 1);
  EXPECT_EQ(rep.actuation.holds, 0);
  EXPECT_TRUE(rep.actuation.ok());
}

// A hand-made recording: step 1's command missed its period and the plant held u(0) (documented
// by its deadline_miss event), step 2's applied input is not the recorded command, step 3 has no
// command and no hold. The check lists exactly steps 2 and 3.
TEST(Analysis, ActuationListsEveryStepWhereTheAppliedInputIsNotTheRecordedCommand) {
  TempDir tmp;
  const fs::path db = tmp.path() / "run.db";
  {
    rec::RunWriter w(db);
    rec::RunInfo info;
    info.run_id = "hand";
    info.mode = "realtime";
    info.scenario = "hand-made";
    info.config_json = "{}";
    w.begin_run(info);
    const std::array<std::array<double, 3>, 5> applied{{{0, 0, 0}, {1, 1, 1}, {1, 1, 1}, {9, 9, 9}, {4, 4, 4}}};
    for (int k = 0; k < 5; ++k) {
      rec::PlantStateRow s;  // zeros of the quad-tilt-wing's sizes but the applied input
      s.step = k;
      s.x = s.x_true = std::vector<double>(6);
      s.ydes = s.disturbance = std::vector<double>(3);
      s.u_prev.assign(applied[static_cast<std::size_t>(k)].begin(), applied[static_cast<std::size_t>(k)].end());
      w.push(s);
    }
    for (const auto& [k, u] : std::vector<std::pair<int, std::array<double, 3>>>{{0, {1, 1, 1}}, {2, {2, 2, 2}}}) {
      rec::CommandRow c;
      c.step = k;
      c.u.assign(u.begin(), u.end());
      w.push(c);
    }
    rec::EventRow miss;
    miss.step = 1;
    miss.kind = "deadline_miss";
    miss.source = "plant";
    w.push(miss);
    w.end_run();
  }
  rec::RunReader r(db);
  const auto a = an::check_actuation(r, "hand");
  EXPECT_EQ(a.checked, 4);
  EXPECT_EQ(a.holds, 1);
  ASSERT_EQ(a.mismatches.size(), 2u);
  EXPECT_EQ(a.mismatches[0].step, 2);
  ASSERT_TRUE(a.mismatches[0].recorded);
  EXPECT_EQ((*a.mismatches[0].recorded)[0], 2.0);
  EXPECT_EQ(a.mismatches[0].applied[0], 9.0);
  EXPECT_EQ(a.mismatches[1].step, 3);
  EXPECT_FALSE(a.mismatches[1].recorded);
  // The report says so.
  const auto rep = an::analyze_run(r, "hand");
  std::ostringstream md;
  an::write_markdown(md, rep);
  EXPECT_NE(md.str().find("2 mismatches"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("| 2 | 9, 9, 9 | 2, 2, 2 |"), std::string::npos) << md.str();
}

namespace {

// A perturbed run made by hand from the nominal one: its trajectory is the true state, the
// measurement carries a bias and a deterministic error, and a disturbance acts from t = 0.3 s.
LoopRun perturbed_by_hand() {
  LoopRun r = run_lambda1();
  for (auto& s : r.result.steps) {
    s.x_true = s.x;
    for (int i = 0; i < 6; ++i) s.x[i] = s.x_true[i] + 0.02 + 0.005 * std::sin(0.7 * s.step + i);
    s.disturbance = s.t >= 0.3 ? Eigen::Vector3d(0.01, -0.02, 0.0) : Eigen::Vector3d::Zero();
  }
  return r;
}

std::vector<double> true_output(const ctl::ClosedLoopResult& r, int i) {
  std::vector<double> y;
  for (const auto& s : r.steps) y.push_back(s.x_true[2 * i]);
  return y;
}

}  // namespace

// The indexes are computed on the recorded true state (xt), not on the measured x.
TEST(Analysis, IndexesAreComputedOnTheTrueOutputs) {
  TempDir tmp;
  const LoopRun run = perturbed_by_hand();
  const fs::path db = record(tmp.path() / "run.db", run, "p1");
  rec::RunReader reader(db);
  const auto rows = reader.plant_state("p1");
  ASSERT_EQ(rows.size(), run.result.steps.size());
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto& s = run.result.steps[k];
    for (int i = 0; i < 6; ++i) {
      ASSERT_EQ(rows[k].x[i], s.x[i]);
      ASSERT_EQ(rows[k].x_true[i], s.x_true[i]);
    }
    for (int i = 0; i < 3; ++i) ASSERT_EQ(rows[k].disturbance[i], s.disturbance[i]);
  }

  const an::RunReport rep = an::analyze_run(reader, "p1");
  const double Ts = run.cfg.scenario.Ts;
  int differ = 0;
  std::array<double, kChannels> errs{};
  for (int i = 0; i < kChannels; ++i) {
    const auto y = true_output(run.result, i), ym = output(run.result, i);
    const double r = run.result.steps.back().y_des[i];
    const auto st = tsmpc::metrics::step_indexes(y, Ts, y.front(), r);
    const auto& c = rep.channels[i];
    SCOPED_TRACE(c.output);
    EXPECT_EQ(c.y0, y.front());
    expect_same(c.rt, st.rise_time);
    expect_same(c.st, st.settling_time);
    expect_same(c.ov, st.overshoot_pct);
    expect_same(c.se, st.static_error);
    // The measured series gives other numbers: the test sees which one was used.
    const auto sm = tsmpc::metrics::step_indexes(ym, Ts, ym.front(), r);
    if (std::abs(sm.static_error - st.static_error) > 1e-3) ++differ;

    EXPECT_EQ(rep.series.y[i], y);
    EXPECT_EQ(rep.series.y_meas[i], ym);
    double err = 0, dmax = 0;
    for (std::size_t k = 0; k < y.size(); ++k) {
      err = std::max(err, std::abs(ym[k] - y[k]));
      dmax = std::max(dmax, std::abs(run.result.steps[k].disturbance[i]));
      ASSERT_EQ(rep.series.disturbance[i][k], run.result.steps[k].disturbance[i]);
    }
    EXPECT_EQ(rep.sensor_error_max[i], err);
    errs[i] = err;
    EXPECT_EQ(rep.disturbance_max[i], dmax);
  }
  EXPECT_EQ(differ, kChannels);
  EXPECT_EQ(rep.disturbance_max[0], 0.01);
  EXPECT_EQ(rep.disturbance_max[1], 0.02);
  EXPECT_EQ(rep.disturbance_max[2], 0.0);

  std::ostringstream md;
  an::write_markdown(md, rep);
  EXPECT_NE(md.str().find("Indexes are computed on the true outputs"), std::string::npos);
  char row[96];
  std::snprintf(row, sizeof row, "| theta | %.6g | d2 | 0.02 |", errs[1]);
  EXPECT_NE(md.str().find(row), std::string::npos) << row << "\n" << md.str();
  an::write_json(tmp.path() / "report.json", rep);
  const auto j = nlohmann::json::parse(read_bytes(tmp.path() / "report.json"));
  EXPECT_EQ(j["plant"]["disturbance_max"][1].get<double>(), 0.02);

  // The plots: outputs with the measured points, and the disturbance, which a nominal run has not
  // (its report in the same directory removes the perturbed run's disturbance.png).
  an::PlotOptions o;
  o.width = 640;
  o.height = 480;
  const auto files = an::plot_report(rep, tmp.path() / "plots", o);
  ASSERT_EQ(files.size(), 6u);
  EXPECT_EQ(files.back(), tmp.path() / "plots" / "disturbance.png");
  for (const auto& f : files) {
    const Png p = read_png(f);
    SCOPED_TRACE(f.string());
    EXPECT_TRUE(p.signature);
    EXPECT_EQ(p.width, 640u);
    EXPECT_EQ(p.height, 480u);
  }
  const fs::path nominal_db = record(tmp.path() / "nominal.db", run_lambda1(), "n1");
  const auto nominal = an::analyze_run(rec::RunReader(nominal_db));
  for (int i = 0; i < kChannels; ++i) {
    EXPECT_EQ(nominal.sensor_error_max[i], 0.0);
    EXPECT_EQ(nominal.disturbance_max[i], 0.0);
  }
  EXPECT_EQ(an::plot_report(nominal, tmp.path() / "plots", o).size(), 5u);
  EXPECT_FALSE(fs::exists(tmp.path() / "plots" / "disturbance.png"));
}

// Saturation per input against a hand-made command series with known runs on the bounds.
TEST(Analysis, SaturationIsCountedFromTheBlendedCommands) {
  TempDir tmp;
  LoopRun run = run_lambda1();
  const ctl::InputVec lo = run.cfg.bounds.u_min, hi = run.cfg.bounds.u_max;
  const int n = static_cast<int>(run.result.steps.size());
  ASSERT_GE(n, 50);
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd& u = run.result.steps[static_cast<std::size_t>(k)].blend.u;
    u = 0.5 * hi;                                // inside the bounds
    if (k >= 3 && k < 8) u[0] = hi[0];           // 5 on u_max
    if (k >= 10 && k < 12) u[0] = lo[0];         // 2 on u_min
    if (k == 20) u[0] = hi[0] - 0.5e-9;          // within the tolerance: on the bound
    if (k == 21) u[0] = hi[0] - 5e-9;            // not
    if (k == 40) u[1] = hi[1] + 1e-6;            // beyond the bound
    if (k >= 41 && k < 44) u[1] = lo[1];         // 3 on u_min
  }
  const fs::path db = record(tmp.path() / "run.db", run, "sat");
  const auto rep = an::analyze_run(rec::RunReader(db));
  const std::array<std::array<std::size_t, 3>, 3> want{{{8, 5, 0}, {3, 3, 1}, {0, 0, 0}}};  // samples, longest, beyond
  for (int i = 0; i < kChannels; ++i) {
    SCOPED_TRACE(i);
    ASSERT_TRUE(rep.channels[i].saturation.has_value()) << rep.channels[i].note;
    EXPECT_EQ(rep.channels[i].saturation->samples, want[i][0]);
    EXPECT_EQ(rep.channels[i].saturation->longest, want[i][1]);
    EXPECT_EQ(rep.channels[i].saturation->beyond, want[i][2]);
  }
  ASSERT_FALSE(rep.warnings.empty());
  EXPECT_EQ(rep.warnings.back(), "u2: 1 commands beyond the configuration's input bounds [-0.1, 0.1] (section Saturation)");

  std::ostringstream md;
  an::write_markdown(md, rep);
  EXPECT_NE(md.str().find("## Saturation"), std::string::npos);
  EXPECT_NE(md.str().find("| u1 | -0.1 | 0.1 | 8 | 8 | 5 | 0.5 | 0 |"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("| u2 | -0.1 | 0.1 | 3 | 3 | 3 | 0.3 | 1 |"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("| u3 | -0.05 | 0.05 | 0 | 0 | 0 | 0 | 0 |"), std::string::npos) << md.str();
  an::write_indexes_csv(tmp.path() / "indexes.csv", rep);
  const auto csv = lines(tmp.path() / "indexes.csv");
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_NE(csv[0].find(",rose,settled,sat_samples,sat_longest,sat_beyond,note"), std::string::npos) << csv[0];
  EXPECT_NE(csv[1].find(",8,5,0,"), std::string::npos) << csv[1];
  EXPECT_NE(csv[2].find(",3,3,1,"), std::string::npos) << csv[2];
  an::write_json(tmp.path() / "report.json", rep);
  const auto j = nlohmann::json::parse(read_bytes(tmp.path() / "report.json"));
  EXPECT_EQ(j["channels"][0]["saturation"]["samples"].get<int>(), 8);
  EXPECT_EQ(j["channels"][0]["saturation"]["longest"].get<int>(), 5);
  EXPECT_EQ(j["channels"][1]["saturation"]["beyond"].get<int>(), 1);
  EXPECT_EQ(j["saturation_tolerance"].get<double>(), an::kSaturationTolerance);
}

// A torque beyond what the inputs can cancel: the report shows the command on its bound for the
// rest of the run and the output lost, not a tracking result.
TEST(Analysis, TorqueBeyondTheInputBoundsIsReportedAsSaturation) {
  TempDir tmp;
  std::ifstream f(kConfig);
  std::stringstream text;
  text << f.rdbuf();
  std::string yaml = text.str();
  yaml.replace(yaml.find("  steps: 100"), 12, "  steps: 150");
  yaml += "disturbances:\n  - {kind: step, t: 4.0, torque: [0.0, 0.0, 0.08]}\n";  // |u3| <= 0.05
  LoopRun run{ctl::parse_system_config(yaml, "beyond.yaml"), {}};
  run.result = ctl::run_closed_loop(run.cfg, run.cfg.tuning);
  const fs::path db = record(tmp.path() / "run.db", run, "beyond");
  rec::RunReader reader(db);
  const an::RunReport rep = an::analyze_run(reader, "beyond");
  const auto& psi = rep.channels[2];
  ASSERT_TRUE(psi.saturation);
  EXPECT_GT(psi.saturation->longest, 100u);  // from shortly after t = 4 s to the end
  EXPECT_EQ(psi.saturation->beyond, 0u);     // on the bound, never past it
  EXPECT_FALSE(psi.settled);
  EXPECT_GT(psi.se, 0.1);
  EXPECT_NEAR(rep.disturbance_max[2], 0.08, 1e-15);
  std::ostringstream md;
  an::write_markdown(md, rep);
  EXPECT_NE(md.str().find("## Saturation"), std::string::npos);
}

// A run records the model it flew (its name, SHA-256 and text, in config_json); the analysis reads
// the run's configuration with that text, not with the model file as it is now (edited or gone).
TEST(Analysis, TheRunsConfigurationUsesTheModelItRecorded) {
  TempDir tmp;
  std::string model;
  {
    std::ifstream f(std::string(TSMPC_SOURCE_DIR) + "/deploy/models/qtw.yaml");
    model.assign(std::istreambuf_iterator<char>(f), {});
  }
  const std::string heavier = std::regex_replace(model, std::regex("Ixx: 0.03504"), "Ixx: 0.05");
  std::ofstream(tmp.path() / "heavier.yaml") << heavier;
  std::string system;
  {
    std::ifstream f(kConfig);
    system.assign(std::istreambuf_iterator<char>(f), {});
  }
  std::ofstream(tmp.path() / "system.yaml") << std::regex_replace(system, std::regex("model: qtw"), "model: heavier.yaml");
  LoopRun run{ctl::load_system_config((tmp.path() / "system.yaml").string()), {}};
  ASSERT_EQ(run.cfg.model->parameter("Ixx"), 0.05);
  run.result = ctl::run_closed_loop(run.cfg, run.cfg.tuning, ctl::ClosedLoopOptions{.changes = {}, .steps = 5});
  const fs::path db = tmp.path() / "run.db";
  {
    rec::RunWriter w(db);
    an::record_closed_loop(run.result, run.cfg, w, "r1", an::default_controller_ids(run.cfg.tuning));
  }
  const auto info = rec::RunReader(db).runs().at(0);
  const auto rc = rec::RunConfig::from_json(info.config_json);
  ASSERT_TRUE(rc);
  EXPECT_EQ(rc->model_name, "qtw");
  EXPECT_EQ(rc->model_sha256, run.cfg.model->sha256());
  EXPECT_EQ(rc->model_yaml, heavier);
  std::ofstream(tmp.path() / "heavier.yaml") << model;  // edited since the run
  std::string why;
  auto cfg = an::config_of_run(info, &why);
  ASSERT_TRUE(cfg) << why;
  EXPECT_EQ(cfg->model->parameter("Ixx"), 0.05) << "the recorded model, not the file as it is now";
  EXPECT_EQ(cfg->model->sha256(), run.cfg.model->sha256());
  fs::remove(tmp.path() / "heavier.yaml");  // and gone
  cfg = an::config_of_run(info, &why);
  ASSERT_TRUE(cfg) << why;
  EXPECT_EQ(cfg->model->parameter("Ixx"), 0.05);
}

namespace {

// A model of other sizes than the quad-tilt-wing's: a Duffing oscillator (2 states, 1 input,
// premise z = q^2: 2 regions) with 2 outputs (position and velocity, of other units), so channel 2
// has an output and no input.
const std::string kDuffing = R"yaml(name: duffing2
states:
  - {name: q, unit: m, min: -1, max: 1}
  - {name: w, unit: m/s, min: -2, max: 2}
inputs: [{name: f, unit: N}]
outputs: [{name: position, unit: m, expr: "q"}, {name: velocity, unit: m/s, expr: "w"}]
parameters: {m: 1.0, k: 1.0, k3: 2.0, c: 0.5}
dynamics:
  q: "w"
  w: "(-k*q - k3*q^3 - c*w + f)/m"
premises:
  - {name: z, expr: "q^2", min: 0, max: 1}
quasi_lpv:
  A: [["0", "1"], ["-(k + k3*z)/m", "-c/m"]]
  B: [["0"], ["1/m"]]
)yaml";

const std::string kDuffingSystem = R"yaml(model: duffing2.yaml
scenario:
  name: duffing-step
  Ts: 0.1
  steps: 80
  x0: [0, 0]
  u_prev0: [0]
  references:
    - {t: 0.0, y_des: [0.5, 0]}
constraints:
  u_min: [-2]
  u_max: [2]
  du_min: [-0.5]
  du_max: [0.5]
mpc:
  output_weight: 1.0
  soft_constraints: {linear: 1000.0, quadratic: 100.0}
  qp: {max_iterations: 500, tolerance: 1.0e-10, warm_start: true}
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 100000}
tuning:
  method: manual
  regions:
    - {region: 1, nc: 4, np: 20, lambda: [0.1]}
    - {region: 2, nc: 4, np: 20, lambda: [0.1]}
)yaml";

}  // namespace

// A run of another model is recorded in-process, analysed and reported with its model's sizes,
// names and units: its outputs' indexes on the true state, its input's control indexes, its two
// regions; the tool simulates and reports it too.
TEST(Analysis, ARunOfAnotherModelIsAnalysedWithItsSizes) {
  TempDir tmp;
  std::ofstream(tmp.path() / "duffing2.yaml") << kDuffing;
  std::ofstream(tmp.path() / "system.yaml") << kDuffingSystem;
  LoopRun run{ctl::load_system_config((tmp.path() / "system.yaml").string()), {}};
  ASSERT_EQ(run.cfg.model->nv(), 2);
  run.result = ctl::run_closed_loop(run.cfg, run.cfg.tuning);
  const fs::path db = record(tmp.path() / "run.db", run, "duffing");
  const auto rep = an::analyze_run(rec::RunReader(db), "duffing");
  EXPECT_EQ(rep.model, "duffing2");
  ASSERT_EQ(rep.steps, 80);
  EXPECT_TRUE(rep.complete) << (rep.warnings.empty() ? "" : rep.warnings.front());
  ASSERT_TRUE(rep.sdi_available) << rep.sdi_note;
  ASSERT_EQ(rep.channels.size(), 2u);
  ASSERT_EQ(rep.regions.size(), 2u);
  ASSERT_EQ(rep.series.mu.size(), 2u);
  ASSERT_EQ(rep.series.local.size(), 2u);
  ASSERT_EQ(rep.series.local[1].size(), 1u);
  ASSERT_EQ(rep.series.u.size(), 1u);
  for (const auto& t : rep.completeness)
    if (t.table == "local_control" || t.table == "controller_config")
      EXPECT_EQ(t.expected, t.table == "local_control" ? 2 * rep.steps : 2) << t.table;

  // Output i is the model's output of the true state: x_true[i] here, bit for bit.
  for (std::size_t i = 0; i < 2; ++i) {
    std::vector<double> y;
    for (const auto& s : run.result.steps) y.push_back(s.x_true[static_cast<Eigen::Index>(i)]);
    EXPECT_EQ(rep.series.y[i], y) << i;
    const double r = run.result.steps.back().y_des[static_cast<Eigen::Index>(i)];
    const auto& c = rep.channels[i];
    if (i == 0) {
      const auto st = tsmpc::metrics::step_indexes(y, 0.1, y.front(), r);
      EXPECT_EQ(c.output, "position");
      expect_same(c.rt, st.rise_time);
      expect_same(c.st, st.settling_time);
      expect_same(c.ov, st.overshoot_pct);
      expect_same(c.se, st.static_error);
    }
  }
  const auto ci = tsmpc::metrics::control_indexes(input(run.result, 0), 0.1, 0.0);
  EXPECT_EQ(rep.channels[0].input, "u1");
  expect_same(rep.channels[0].varu, ci.varu);
  expect_same(rep.channels[0].cse, ci.cse);
  expect_same(rep.channels[0].cee, ci.cee);
  ASSERT_TRUE(rep.channels[0].saturation);
  EXPECT_EQ(rep.channels[1].output, "velocity");
  EXPECT_EQ(rep.channels[1].input, "");
  EXPECT_TRUE(std::isnan(rep.channels[1].varu));
  EXPECT_NE(rep.channels[1].note.find("no input u2 (the model has 1)"), std::string::npos) << rep.channels[1].note;
  for (const auto& h : rep.regions) {
    EXPECT_EQ(h.solve_us.n, 80u);
    EXPECT_TRUE(std::isfinite(h.spectral_radius));
  }

  std::ostringstream md;
  an::write_markdown(md, rep);
  for (const char* s : {"| position | u1 |", "| velocity | - |", "| SE | SDI [%] |", "| OA2 |", "u_min [N]",
                        "| position | 0 m | d1 |", "model duffing2's outputs"})
    EXPECT_NE(md.str().find(s), std::string::npos) << s << "\n" << md.str();
  an::write_indexes_csv(tmp.path() / "indexes.csv", rep);
  EXPECT_EQ(lines(tmp.path() / "indexes.csv").size(), 3u);
  an::write_json(tmp.path() / "report.json", rep);
  const auto j = nlohmann::json::parse(read_bytes(tmp.path() / "report.json"));
  EXPECT_EQ(j["channels"].size(), 2u);
  EXPECT_EQ(j["regions"].size(), 2u);
  EXPECT_EQ(j["plant"]["disturbance_max"].size(), 1u);

  // The tool: simulate records it, report analyses and plots it.
  const fs::path db2 = tmp.path() / "sim.db", out = tmp.path() / "out";
  const auto sim = tool(tmp, "simulate '" + (tmp.path() / "system.yaml").string() + "' --db '" + db2.string() + "'");
  ASSERT_EQ(sim.rc, 0) << sim.err;
  const auto t = tool(tmp, "--width 640 --height 480 report '" + db2.string() + "' --out '" + out.string() + "'");
  ASSERT_EQ(t.rc, 0) << t.err;
  EXPECT_NE(t.out.find("| velocity | - |"), std::string::npos) << t.out;
  for (const char* f : {"outputs.png", "controls.png", "memberships.png", "local_vs_blended.png", "solve_times.png"}) {
    const Png p = read_png(out / f);
    SCOPED_TRACE(f);
    EXPECT_TRUE(p.signature);
    EXPECT_EQ(p.width, 640u);
  }
}

// A command that fails writes nothing: simulate into a database that holds the run already is
// refused before anything is written, and the database keeps exactly what it had.
TEST(Analysis, SimulateIntoARunThatExistsIsRefusedAndWritesNothing) {
  TempDir tmp;
  const fs::path db = tmp.path() / "runs.db";
  const std::string sim = "simulate '" + kConfig + "' --db '" +
                          db.string() + "' --run demo";
  const auto first = tool(tmp, sim);
  ASSERT_EQ(first.rc, 0) << first.err;
  const auto count = [&] {
    rec::RunReader r(db);
    std::size_t rows = 0;
    for (const auto& run : r.runs())
      rows += r.plant_state(run.run_id).size() + r.local_control(run.run_id).size() + r.commands(run.run_id).size() +
              r.events(run.run_id).size() + r.controller_configs(run.run_id).size();
    return std::make_pair(r.runs().size(), rows);
  };
  const auto before = count();
  const auto again = tool(tmp, sim);
  EXPECT_EQ(again.rc, 2) << again.err;
  EXPECT_NE(again.err.find("already holds run 'demo': give another --run"), std::string::npos) << again.err;
  EXPECT_EQ(count(), before);
  rec::RunReader r(db);
  ASSERT_EQ(r.runs().size(), 1u);
  EXPECT_EQ(r.incomplete_runs().size(), 0u);
}

// A row whose array is not of its run's model's size is refused by name.
TEST(Analysis, ARowNotOfTheModelsSizeIsRefused) {
  TempDir tmp;
  const fs::path db = tmp.path() / "run.db";
  {
    rec::RunWriter w(db);
    rec::RunInfo info;
    info.run_id = "short";
    info.mode = "realtime";
    info.scenario = "hand-made";
    info.config_json = "{}";  // before models were recorded: the quad-tilt-wing
    w.begin_run(info);
    rec::PlantStateRow s;
    s.x = s.x_true = std::vector<double>(5);
    s.u_prev = s.ydes = s.disturbance = std::vector<double>(3);
    w.push(s);
    w.end_run();
  }
  try {
    an::analyze_run(rec::RunReader(db), "short");
    FAIL() << "expected an AnalysisError";
  } catch (const an::AnalysisError& e) {
    EXPECT_NE(std::string(e.what()).find("run short plant_state.x at step 0: 5 values where its model 'qtw' has 6"),
              std::string::npos)
        << e.what();
  }
}

// A scenario with several reference steps (the quadruple tank at P-: y1 steps at 0, 1000 and
// 1500 s, y2 at 500 and 1500 s): each step is measured on its own segment, from the step to the
// sample before the next step of any output, with metrics::step_indexes on the outputs this test
// recomputes from the recorded true levels (y = kc h); the channel's RT/ST/OV are its output's
// first step's, its SE the record's last sample against the last reference.
TEST(Analysis, EveryReferenceStepIsMeasuredOnItsOwnSegment) {
  TempDir tmp;
  const fs::path db = tmp.path() / "tank.db";
  const std::string cfg = std::string(TSMPC_SOURCE_DIR) + "/deploy/config/quadtank-min-phase.yaml";
  const auto sim = tool(tmp, "simulate '" + cfg + "' --db '" + db.string() + "' --run tank");
  ASSERT_EQ(sim.rc, 0) << sim.err;
  const rec::RunReader reader(db);
  const auto rep = an::analyze_run(reader, "tank");
  const auto ps = reader.plant_state("tank");
  ASSERT_EQ(ps.size(), 400u);
  const double kc = 0.5, Ts = 5.0;
  struct Expected {
    std::size_t output;
    std::size_t k, end;
    double r;
  };
  const std::vector<Expected> want{{0, 0, 100, 6.7}, {1, 100, 200, 5.85}, {0, 200, 300, 5.7}, {0, 300, 400, 6.2},
                                   {1, 300, 400, 6.85}};
  ASSERT_EQ(rep.reference_steps.size(), want.size());
  for (std::size_t n = 0; n < want.size(); ++n) {
    const auto& w = want[n];
    const auto& got = rep.reference_steps[n];
    SCOPED_TRACE("step " + std::to_string(n));
    EXPECT_EQ(got.output, w.output);
    EXPECT_EQ(got.k, static_cast<std::int64_t>(w.k));
    EXPECT_EQ(got.samples, static_cast<std::int64_t>(w.end - w.k));
    EXPECT_DOUBLE_EQ(got.r, w.r);
    std::vector<double> y;
    for (std::size_t k = w.k; k < w.end; ++k) y.push_back(kc * ps[k].x_true[w.output]);
    const auto m = tsmpc::metrics::step_indexes(y, Ts, y.front(), w.r);
    EXPECT_NEAR(got.y0, y.front(), 1e-12);
    EXPECT_NEAR(got.rt, m.rise_time, 1e-9);
    EXPECT_NEAR(got.st, m.settling_time, 1e-9);
    EXPECT_NEAR(got.ov, m.overshoot_pct, 1e-9);
    EXPECT_NEAR(got.se, std::abs(w.r - y.back()), 1e-12);
    // The other output's largest error meanwhile, unless it steps at the same sample.
    if (w.k == 300) {
      EXPECT_TRUE(std::isnan(got.interaction));
    } else {
      double worst = 0;
      for (std::size_t k = w.k; k < w.end; ++k)
        worst = std::max(worst, std::abs(kc * ps[k].x_true[1 - w.output] - ps[k].ydes[1 - w.output]));
      EXPECT_NEAR(got.interaction, worst, 1e-12);
      EXPECT_GT(got.interaction, 0.0);
    }
  }
  ASSERT_EQ(rep.channels.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& first = rep.reference_steps[i];  // y1's at 0 s, y2's at 500 s
    EXPECT_EQ(rep.channels[i].rt, first.rt);
    EXPECT_EQ(rep.channels[i].st, first.st);
    EXPECT_EQ(rep.channels[i].ov, first.ov);
    EXPECT_NEAR(rep.channels[i].se, std::abs(rep.channels[i].r - kc * ps.back().x_true[i]), 1e-12);
  }
  std::ostringstream md;
  an::write_markdown(md, rep);
  EXPECT_NE(md.str().find("## Reference steps"), std::string::npos);
  // The paper's single step at t = 0 has no such section: its indexes are the table's.
  const auto one = an::analyze_run(rec::RunReader(record(tmp.path() / "qtw.db", run_lambda1(), "r1")), "r1");
  ASSERT_EQ(one.reference_steps.size(), 3u);
  for (const auto& s : one.reference_steps) EXPECT_EQ(s.samples, one.steps);
  std::ostringstream md1;
  an::write_markdown(md1, one);
  EXPECT_EQ(md1.str().find("## Reference steps"), std::string::npos);
}

// An in-process run of a search tuner's tuning records its method's class, as the distributed
// loop's ControllerConfig does ("metaheuristic" for pso), so the MCAP export takes its rows.
TEST(Analysis, AnInProcessPsoRunRecordsTheMethodClassTheExportReads) {
  TempDir tmp;
  LoopRun run = make_run(1.0);
  run.cfg.tuning.method = "pso";
  const fs::path db = record(tmp.path() / "pso.db", run, "p1");
  const rec::RunReader reader(db);
  const auto rows = reader.controller_configs("p1");
  ASSERT_EQ(rows.size(), 4u);
  for (const auto& c : rows) {
    EXPECT_EQ(c.method, "metaheuristic");
    EXPECT_EQ(c.controller_id.rfind("pso-r", 0), 0u) << c.controller_id;
  }
  const auto out = tool(tmp, "export '" + db.string() + "' --format mcap --out '" + (tmp.path() / "p.mcap").string() + "'");
  ASSERT_EQ(out.rc, 0) << out.err;
  EXPECT_EQ(out.err.find("not exported"), std::string::npos) << out.err;
}
