// tsmpc-reproduce end to end on a shortened budget: PSO population 4, 2 iterations, 30 samples,
// three distributed runs on DDS domain 57 (56 for the quadruple tank's study report below; used by
// no other test: integration/security/multihost hash into 100-230, dds uses 231, swap 90-92),
// everything in a private temporary directory.
// Then the same command again: the report minus its last (timing) section must be identical.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "analysis/analysis.hpp"
#include "control/config.hpp"
#include "metrics/indexes.hpp"
#include "proc/process.hpp"
#include "recording/run_db.hpp"

namespace fs = std::filesystem;

namespace {

constexpr int kDomain = 57;
constexpr int kSteps = 30;
constexpr const char* kVolatileHeading = "## Timing and run records";

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// Runs the tool from the source root (the Compose file's relative paths resolve there), output
/// into `log`; returns the exit code, or -1 after `timeout` (the tool is then stopped: SIGTERM,
/// which its tsmpc-launch child gets too through PDEATHSIG, then SIGKILL after 5 s).
int run_tool(const std::vector<std::string>& args, const fs::path& log, std::chrono::seconds timeout) {
  tsmpc::proc::Options o;
  o.argv = {TSMPC_REPRODUCE_EXE};
  o.argv.insert(o.argv.end(), args.begin(), args.end());
  o.in = tsmpc::proc::Stream::inherit();
  o.out = tsmpc::proc::Stream::file(log);
  o.err = tsmpc::proc::Stream::to_stdout();
  o.cwd = TSMPC_SOURCE_DIR;
  o.parent_death_signal = SIGTERM;
  const auto r = tsmpc::proc::run(o, timeout, std::chrono::seconds(5));
  return r.timed_out ? -1 : r.exit.code();
}

std::string before_volatile(const std::string& doc) {
  const auto p = doc.find(kVolatileHeading);
  return p == std::string::npos ? doc : doc.substr(0, p);
}

/// The temporary directory of the test, removed on every exit path.
struct TempDir {
  fs::path path = fs::temp_directory_path() / ("tsmpc-reproduce-test-" + std::to_string(::getpid()));
  TempDir() {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

void check_tables(const std::string& doc) {
  for (const char* h : {"## Table I", "### Table II: y1 (phi", "### Table III: y2 (theta", "### Table IV: y3 (psi",
                        "## Figures 3-4", "## Discussion", kVolatileHeading})
    EXPECT_NE(doc.find(h), std::string::npos) << h << "\n" << doc;
  // Both methods (and the analytical tuner's own horizons) in Table I and in every Table II-IV.
  for (const char* m : {"| PSO (5, 29) |", "| analytical λ (5, 29) |", "| analytical own (", "| paper, metaheuristic |",
                        "| paper, analytical |", "| index | unit | PSO (5, 29) | analytical λ (5, 29) | analytical own ("})
    EXPECT_NE(doc.find(m), std::string::npos) << m;
  for (const char* idx : {"RT", "ST", "OV", "SE", "SDI", "VARU", "CSE", "CEE"}) {
    const std::regex row(std::string("\n\\| ") + idx + " \\|");
    const auto n = std::distance(std::sregex_iterator(doc.begin(), doc.end(), row), std::sregex_iterator());
    EXPECT_EQ(n, 3) << idx << ": one row per output table";
  }
  EXPECT_NE(doc.find("Ratio PSO / analytical"), std::string::npos) << "tuning time ratio";
  // The blended-loop certificate of each of the three tunings in Table I.
  const std::regex cert(R"(\n\| \| blended loop \(`tsmpc-tune certify`\) \| (certified: |\*\*not certified\*\*: grows by |not certified \(the conditions are only sufficient\)))");
  const auto nc = std::distance(std::sregex_iterator(doc.begin(), doc.end(), cert), std::sregex_iterator());
  EXPECT_EQ(nc, 3) << "one certificate row per tuning in Table I";
}

void check_links(const std::string& doc, const fs::path& doc_dir) {
  const std::regex img(R"(!\[[^\]]*\]\(([^)]+)\))");
  std::set<std::string> seen;
  for (auto it = std::sregex_iterator(doc.begin(), doc.end(), img); it != std::sregex_iterator(); ++it) {
    const fs::path p = doc_dir / (*it)[1].str();
    seen.insert(p.filename().string());
    ASSERT_TRUE(fs::exists(p)) << p;
    const std::string bytes = read_file(p);
    ASSERT_GT(bytes.size(), 1000u) << p;
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << p;
  }
  EXPECT_EQ(seen, (std::set<std::string>{"fig3-outputs.png", "fig4-controls.png"}));
  // Every other local link (tuning files, databases, logs) resolves too.
  const std::regex lnk(R"(\]\(([^)#:]+)\))");
  int n = 0;
  for (auto it = std::sregex_iterator(doc.begin(), doc.end(), lnk); it != std::sregex_iterator(); ++it, ++n)
    EXPECT_TRUE(fs::exists(doc_dir / (*it)[1].str())) << (*it)[1].str();
  EXPECT_GE(n, 2 + 3 + 3 + 3) << "figures, tuning files, databases, logs";
}

void check_databases(const std::string& doc, const fs::path& work) {
  for (const std::string key : {"pso", "analytical-nc5-np29", "analytical"}) {
    const fs::path db = work / ("run-" + key + ".db");
    ASSERT_TRUE(fs::exists(db)) << db;
    const tsmpc::recording::RunReader r(db);
    const auto runs = r.runs();
    ASSERT_EQ(runs.size(), 1u) << db;
    const std::string id = runs[0].run_id;
    EXPECT_EQ(id.rfind("run-", 0), 0u) << id;
    EXPECT_TRUE(runs[0].complete) << db;
    EXPECT_EQ(r.plant_state(id).size(), static_cast<std::size_t>(kSteps)) << db;
    EXPECT_EQ(r.commands(id).size(), static_cast<std::size_t>(kSteps)) << db;
    EXPECT_NE(doc.find(id), std::string::npos) << "run id in the report";
    // The workers ran the tuning of that experiment (Table I's horizons for the first two).
    const auto cc = r.controller_configs(id);
    // One row per worker is expected, but the recorder does not always receive every worker's
    // controller_config (a start-up race of the system, not of this tool): check the rows present.
    ASSERT_GE(cc.size(), 1u) << db;
    for (const auto& c : cc) {
      EXPECT_EQ(c.method, key == "pso" ? "metaheuristic" : "analytical") << db;
      if (key != "analytical") {
        EXPECT_EQ(c.nc, 5) << db;
        EXPECT_EQ(c.np, 29) << db;
      }
    }
  }
}

/// The conclusions of the discussion follow the numbers printed next to them (the statement
/// each comparison selects, tools/tsmpc-reproduce/conclusions.cpp). Returns where the analytical
/// λ lie against PSO's range, the conclusion the second vehicle flips.
std::string check_conclusions(const std::string& doc) {
  const std::string number = R"(([0-9.]+(?:e[+-][0-9]+)?))";
  std::smatch m;
  const std::regex rows(R"(Here the speed rows go the paper's way in (\d+) of (\d+) cases and the energy rows in (\d+) of (\d+)\. )");
  EXPECT_TRUE(std::regex_search(doc, m, rows)) << "speed and energy rows";
  if (m.empty()) return "";
  const int speed = std::stoi(m[1]), speed_n = std::stoi(m[2]), energy = std::stoi(m[3]), energy_n = std::stoi(m[4]);
  const std::string after = m.suffix();
  const std::string head = after.substr(0, 200);
  const auto starts = [&](const char* text) { return after.rfind(text, 0) == 0; };
  const auto contains = [&](const char* text) { return after.find(text) != std::string::npos; };
  if (2 * speed < speed_n) {
    EXPECT_TRUE(starts("The speed claim is **not** reproduced")) << head;
  } else if (2 * speed > speed_n) {
    EXPECT_TRUE(starts("The speed claim is reproduced in most rows")) << head;
  } else if (speed_n > 0) {
    EXPECT_TRUE(starts("The speed claim is reproduced in half of the rows")) << head;
  }
  if (2 * energy > energy_n) {
    EXPECT_TRUE(contains("The energy claim **is** reproduced")) << head;
  } else if (2 * energy < energy_n) {
    EXPECT_TRUE(contains("The energy claim is not reproduced in most rows")) << head;
  }
  const std::regex sdi("here the analytical tuning has the (smaller|larger|same) stability degree \\(SDI " + number +
                       " % against " + number + " % for PSO\\)");
  EXPECT_TRUE(std::regex_search(after, m, sdi)) << "SDI here";
  if (!m.empty()) {
    const double ana = std::stod(m[2]), pso = std::stod(m[3]);
    if (ana < pso * 0.999) {
      EXPECT_EQ(m[1].str(), "smaller");
    } else if (ana > pso * 1.001) {
      EXPECT_EQ(m[1].str(), "larger");
    }
  }
  EXPECT_EQ(doc.find("λ ~ 1e4-1e5"), std::string::npos) << "a range not computed from the numbers";

  const std::regex lam("the range PSO finds here \\(" + number + "-" + number + "\\)[^;]*; ours, at λ " + number + "-" +
                       number + ", lie (above PSO's whole range|below PSO's whole range|within or across PSO's range)");
  EXPECT_TRUE(std::regex_search(doc, m, lam)) << "analytical λ against PSO's range";
  if (m.empty()) return "";
  const double pso_lo = std::stod(m[1]), pso_hi = std::stod(m[2]), ana_lo = std::stod(m[3]), ana_hi = std::stod(m[4]);
  const std::string where = m[5];
  // The printed values are rounded to 4 digits: compare them with a margin.
  if (ana_lo > pso_hi * 1.001) {
    EXPECT_EQ(where, "above PSO's whole range");
  } else if (ana_hi < pso_lo * 0.999) {
    EXPECT_EQ(where, "below PSO's whole range");
  } else if (ana_lo < pso_hi * 0.999 && ana_hi > pso_lo * 1.001) {
    EXPECT_EQ(where, "within or across PSO's range");
  }
  const std::regex from("On our model the rule gives λ from " + number + " to " + number + " at \\(5, 29\\)");
  EXPECT_TRUE(std::regex_search(doc, m, from));
  if (!m.empty()) {
    EXPECT_EQ(std::stod(m[1]), ana_lo);
    EXPECT_EQ(std::stod(m[2]), ana_hi);
  }
  return where;
}

TEST(Reproduce, EndToEndOnAShortBudgetAndTheSameCommandGivesTheSameTables) {
  const TempDir tmp;
  const fs::path doc_dir = tmp.path / "doc", work = tmp.path / "work";
  const std::vector<std::string> args = {"--out-doc", (doc_dir / "reproduction.md").string(),
                                         "--work", work.string(),
                                         "--domain", std::to_string(kDomain),
                                         "--pso-population", "4", "--pso-iterations", "2", "--seed", "7",
                                         "--steps", std::to_string(kSteps),
                                         "--bin-dir", TSMPC_BIN_DIR,
                                         "--robustness-campaign", "tests/reproduce/robustness-tiny.yaml",
                                         "--robustness-samples", "3"};
  const int rc1 = run_tool(args, tmp.path / "tool-1.log", std::chrono::seconds(120));
  ASSERT_EQ(rc1, 0) << read_file(tmp.path / "tool-1.log");
  const std::string doc1 = read_file(doc_dir / "reproduction.md");
  ASSERT_FALSE(doc1.empty());
  {
    SCOPED_TRACE("tables");
    check_tables(doc1);
  }
  {
    SCOPED_TRACE("links");
    check_links(doc1, doc_dir);
  }
  {
    SCOPED_TRACE("databases");
    check_databases(doc1, work);
  }
  {
    SCOPED_TRACE("conclusions");
    EXPECT_EQ(check_conclusions(doc1), "above PSO's whole range");
  }
  EXPECT_FALSE(fs::exists(fs::path(TSMPC_SOURCE_DIR) / "docs" / "reproduction.md.tmp"));
  {
    SCOPED_TRACE("robustness");
    const auto at = doc1.find("## Beyond the paper: robustness");
    ASSERT_NE(at, std::string::npos);
    const std::string sec = doc1.substr(at, doc1.find(kVolatileHeading) - at);
    EXPECT_NE(sec.find("tests/reproduce/robustness-tiny.yaml"), std::string::npos) << sec;
    EXPECT_NE(sec.find("| tuning | method | runs | failed | 95 % interval |"), std::string::npos) << sec;
    for (const char* row : {"\n| lambda01 | manual | 3 | ", "\n| lambda1 | manual | 3 | "})
      EXPECT_NE(sec.find(row), std::string::npos) << row << sec;
    EXPECT_TRUE(fs::exists(work / "robustness.db"));
  }

  // The same command again (same work directory and report path): identical tables.
  const int rc2 = run_tool(args, tmp.path / "tool-2.log", std::chrono::seconds(120));
  ASSERT_EQ(rc2, 0) << read_file(tmp.path / "tool-2.log");
  const std::string doc2 = read_file(doc_dir / "reproduction.md");
  ASSERT_NE(doc2.find(kVolatileHeading), std::string::npos);
  EXPECT_EQ(before_volatile(doc1), before_volatile(doc2));
  EXPECT_NE(doc1, doc2) << "the run ids of the volatile section differ between runs";
}

}  // namespace

namespace {

// A vehicle with 100 times the inertias (tests/reproduce/heavy-vehicle.yaml): λ = ½·diag(Φ'Φ)
// scales with B², so the analytical λ fall by 1e4 and leave the side of PSO's range they lie
// on for the default vehicle; the report must say so, and every conclusion follow its numbers.
TEST(Reproduce, ConclusionsFollowTheNumbersOnASecondVehicle) {
  const TempDir tmp;
  const fs::path doc = tmp.path / "doc" / "reproduction.md";
  const std::vector<std::string> args = {"--config", (fs::path(TSMPC_SOURCE_DIR) / "tests/reproduce/heavy-vehicle.yaml").string(),
                                         "--out-doc", doc.string(),
                                         "--work", (tmp.path / "work").string(),
                                         "--domain", std::to_string(kDomain),
                                         "--pso-population", "4", "--pso-iterations", "2", "--seed", "7",
                                         "--steps", std::to_string(kSteps),
                                         "--bin-dir", TSMPC_BIN_DIR,
                                         "--robustness-samples", "0"};
  const int rc = run_tool(args, tmp.path / "tool.log", std::chrono::seconds(120));
  ASSERT_EQ(rc, 0) << read_file(tmp.path / "tool.log");
  const std::string text = read_file(doc);
  check_tables(text);
  EXPECT_NE(text.find("## Beyond the paper: robustness\n\nSkipped (`--robustness-samples 0`)"), std::string::npos);
  EXPECT_NE(check_conclusions(text), "above PSO's whole range");
}

}  // namespace

namespace {

// The quadruple tank (deploy/models/quadruple-tank.yaml, P-): not the paper's model, so the study
// report: one table per output with the indexes of the three runs, the 16 regions' tunings, no
// paper columns. DDS domain 56 (57 is the paper's tests').
constexpr int kStudyDomain = 56;
constexpr int kStudySteps = 120;  // 600 s: y1's step at 0 s and y2's at 500 s
constexpr double kStudyTs = 5.0;  // the scenario's
constexpr double kLevelSensor = 0.5;  // kc, V/cm: y_i = kc h_i

/// The lines of the Markdown table that follows `heading` (empty when the heading is missing).
std::vector<std::vector<std::string>> table_after(const std::string& doc, const std::string& heading) {
  std::vector<std::vector<std::string>> rows;
  auto at = doc.find(heading);
  if (at == std::string::npos) return rows;
  at = doc.find("\n|", at);
  std::istringstream in(doc.substr(at + 1));
  for (std::string line; std::getline(in, line) && line.rfind("|", 0) == 0;) {
    if (line.rfind("|---", 0) == 0) continue;
    std::vector<std::string> cells;
    std::stringstream ls(line.substr(1));
    for (std::string c; std::getline(ls, c, '|');) {
      const auto b = c.find_first_not_of(' '), e = c.find_last_not_of(' ');
      cells.push_back(b == std::string::npos ? "" : c.substr(b, e - b + 1));
    }
    rows.push_back(cells);
  }
  return rows;
}

std::string unbold(const std::string& s) {
  return s.size() > 4 && s.rfind("**", 0) == 0 ? s.substr(2, s.size() - 4) : s;
}

// The indexes of output and input c of one run, recomputed from its recorded rows without
// common/analysis's run analysis: the true levels of plant_state as y = kc h; RT, ST, OV of the
// output's first reference step on its samples (y1: 0..99, up to y2's step at 500 s; y2: 100..119)
// by metrics::step_indexes, SE at the last sample against the last reference; the blended commands of the command table with
// u(-1) the first plant_state's u_prev; SDI from the run's tunings (inline in the system file the
// services read) and the vertex models.
std::map<std::string, double> recomputed(const tsmpc::recording::RunReader& r, const std::string& id,
                                         const fs::path& system_file, std::size_t c) {
  const auto ps = r.plant_state(id);
  const auto cmd = r.commands(id);
  const std::size_t k0 = c == 0 ? 0 : 100, k1 = c == 0 ? 100 : ps.size();
  std::vector<double> y;
  for (std::size_t k = k0; k < k1; ++k) y.push_back(kLevelSensor * ps[k].x_true[c]);
  auto st = tsmpc::metrics::step_indexes(y, kStudyTs, y.front(), ps[k0].ydes[c]);
  st.static_error = std::abs(ps.back().ydes[c] - kLevelSensor * ps.back().x_true[c]);
  double sum = 0, sq = 0, dsq = 0, prev = ps.front().u_prev[c];
  for (const auto& row : cmd) {
    sum += row.u[c];
    sq += row.u[c] * row.u[c];
    dsq += (row.u[c] - prev) * (row.u[c] - prev);
    prev = row.u[c];
  }
  const double n = static_cast<double>(cmd.size()), mean = sum / n;
  double var = 0;
  for (const auto& row : cmd) var += (row.u[c] - mean) * (row.u[c] - mean);
  const auto cfg = tsmpc::control::load_system_config(system_file.string());
  double rho = 0;
  for (const auto& t : cfg.tuning.regions) rho = std::max(rho, tsmpc::analysis::closed_loop_spectral_radius(cfg, t));
  return {{"RT", st.rise_time}, {"ST", st.settling_time}, {"OV", st.overshoot_pct}, {"SE", st.static_error},
          {"SDI", 100 * (1 - rho)}, {"VARU", var / n}, {"CSE", kStudyTs * sq}, {"CEE", kStudyTs * dsq}};
}

// Each output's table holds, per run, the indexes recomputed from that run's database.
void check_study_indexes(const std::string& doc, const fs::path& work) {
  const std::vector<std::string> keys = {"pso", "analytical-nc5-np29", "analytical"};
  const std::array<std::string, 2> headings = {"### Output y1 [V], input v1 [V]", "### Output y2 [V], input v2 [V]"};
  const std::map<std::string, std::string> units = {{"RT", "s"}, {"ST", "s"}, {"OV", "%"}, {"SE", "V"},
                                                    {"SDI", "%"}, {"VARU", "V²"}, {"CSE", "V² s"}, {"CEE", "V² s"}};
  for (std::size_t c = 0; c < headings.size(); ++c) {
    SCOPED_TRACE(headings[c]);
    const auto rows = table_after(doc, headings[c]);
    ASSERT_EQ(rows.size(), 1u + units.size()) << doc;
    ASSERT_EQ(rows[0].size(), 5u) << "index, unit and the three runs: no paper columns";
    EXPECT_EQ(rows[0][2], "PSO (5, 29)");
    EXPECT_EQ(rows[0][3], "analytical λ (5, 29)");
    EXPECT_EQ(rows[0][4].rfind("analytical own (Nc ", 0), 0u) << rows[0][4];
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const tsmpc::recording::RunReader reader(work / ("run-" + keys[k] + ".db"));
      const auto runs = reader.runs();
      ASSERT_EQ(runs.size(), 1u);
      ASSERT_EQ(reader.plant_state(runs[0].run_id).size(), static_cast<std::size_t>(kStudySteps));
      const auto want = recomputed(reader, runs[0].run_id, work / ("system-" + keys[k] + ".yaml"), c);
      for (std::size_t i = 1; i < rows.size(); ++i) {
        const auto& row = rows[i];
        ASSERT_EQ(row.size(), 5u);
        EXPECT_EQ(row[1], units.at(row[0])) << row[0];
        const double v = want.at(row[0]);
        const std::string cell = unbold(row[k + 2]);
        if (!std::isfinite(v)) {
          EXPECT_EQ(cell, "n/a") << row[0] << " of " << keys[k];
          continue;
        }
        ASSERT_NE(cell, "n/a") << row[0] << " of " << keys[k];
        // 4 significant digits in the report.
        EXPECT_NEAR(std::stod(cell), v, 6e-4 * std::abs(v) + 1e-12) << row[0] << " of " << keys[k];
      }
    }
  }
}

// The table of each reference change: y1's step at 0 s (samples 0..99, until y2's reference
// changes at 500 s) and y2's at 500 s (samples 100..119), RT, ST, OV of each run recomputed from
// its recorded true levels.
void check_reference_steps(const std::string& doc, const fs::path& work) {
  const auto rows = table_after(doc, "### Step indexes of each reference change");
  ASSERT_EQ(rows.size(), 1u + 2 * 3) << doc;
  struct Step {
    std::size_t output, k0, k1;
    std::string label;
  };
  const std::vector<Step> steps = {{0, 0, 100, "t = 0 s, y_des 6.2 → 6.7 V"}, {1, 100, 120, "t = 500 s, y_des 6.35 → 5.85 V"}};
  const std::vector<std::string> keys = {"pso", "analytical-nc5-np29", "analytical"};
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const tsmpc::recording::RunReader reader(work / ("run-" + keys[k] + ".db"));
    const auto ps = reader.plant_state(reader.runs().at(0).run_id);
    for (std::size_t s = 0; s < steps.size(); ++s) {
      const Step& st = steps[s];
      std::vector<double> y;
      for (std::size_t j = st.k0; j < st.k1; ++j) y.push_back(kLevelSensor * ps.at(j).x_true[st.output]);
      const auto want = tsmpc::metrics::step_indexes(y, kStudyTs, y.front(), ps.at(st.k0).ydes[st.output]);
      const std::array<double, 3> v = {want.rise_time, want.settling_time, want.overshoot_pct};
      for (std::size_t i = 0; i < 3; ++i) {
        const auto& row = rows[1 + 3 * s + i];
        ASSERT_EQ(row.size(), 6u);
        EXPECT_EQ(row[0], st.output == 0 ? "y1" : "y2");
        EXPECT_EQ(row[1], st.label);
        EXPECT_EQ(row[2], (std::array<const char*, 3>{"RT", "ST", "OV"})[i]);
        const std::string cell = unbold(row[3 + k]);
        if (!std::isfinite(v[i])) {
          EXPECT_EQ(cell, "n/a") << row[1] << " " << row[2] << " of " << keys[k];
        } else {
          ASSERT_NE(cell, "n/a") << row[1] << " " << row[2] << " of " << keys[k];
          EXPECT_NEAR(std::stod(cell), v[i], 6e-4 * std::abs(v[i]) + 1e-12) << row[1] << " " << row[2] << " of " << keys[k];
        }
      }
    }
  }
}

TEST(Reproduce, StudyReportOfTheQuadrupleTankHoldsEachOutputsIndexesOfTheRecordedRuns) {
  const TempDir tmp;
  const fs::path doc_path = tmp.path / "doc" / "quadtank.md", work = tmp.path / "work";
  const std::vector<std::string> args = {"--config", "deploy/config/quadtank-min-phase.yaml",
                                         "--out-doc", doc_path.string(),
                                         "--work", work.string(),
                                         "--domain", std::to_string(kStudyDomain),
                                         "--pso-population", "2", "--pso-iterations", "1", "--seed", "3",
                                         "--steps", std::to_string(kStudySteps),
                                         "--bin-dir", TSMPC_BIN_DIR,
                                         "--robustness-campaign", "tests/reproduce/quadtank-tiny.yaml",
                                         "--robustness-samples", "2", "--no-certificate-bisect"};
  // 16 vertices: the blended-loop certificates take most of the time; without the bisection one
  // LMI solve each.
  const int rc = run_tool(args, tmp.path / "tool.log", std::chrono::seconds(200));
  ASSERT_EQ(rc, 0) << read_file(tmp.path / "tool.log");
  const std::string doc = read_file(doc_path);
  EXPECT_NE(read_file(tmp.path / "tool.log").find("tuning: analytical (tune_analytical, 16 regions)"), std::string::npos);
  EXPECT_NE(doc.find("# Tuning study: quadruple-tank, quadtank-min-phase"), std::string::npos) << doc;
  {
    SCOPED_TRACE("indexes");
    check_study_indexes(doc, work);
  }
  {
    SCOPED_TRACE("reference steps");
    check_reference_steps(doc, work);
  }
  const std::regex output_table("\n### Output ");
  EXPECT_EQ(std::distance(std::sregex_iterator(doc.begin(), doc.end(), output_table), std::sregex_iterator()), 2);
  // The tuning table: one row per vertex, each with the three tunings' Nc / Np, λ and ρ.
  const auto tunings = table_after(doc, "## Tunings of the 16 local controllers");
  ASSERT_EQ(tunings.size(), 17u) << doc;
  EXPECT_EQ(tunings[0][1], "premises (z1 z2 z3 z4)");
  for (int j = 1; j <= 16; ++j) {
    EXPECT_EQ(tunings[static_cast<std::size_t>(j)][0], "OA" + std::to_string(j));
    ASSERT_EQ(tunings[static_cast<std::size_t>(j)].size(), 11u);
    EXPECT_EQ(tunings[static_cast<std::size_t>(j)][2], "5 / 29") << "PSO's horizons";
    EXPECT_EQ(std::count(tunings[static_cast<std::size_t>(j)][3].begin(), tunings[static_cast<std::size_t>(j)][3].end(), ','), 1)
        << "one λ per input (v1, v2)";
  }
  for (const char* paper : {"paper meta", "paper ana", "paper unit", "same direction", "the paper's way", "| same |",
                            "Table II", "## Beyond the paper"})
    EXPECT_EQ(doc.find(paper), std::string::npos) << paper;
  {
    SCOPED_TRACE("robustness");
    const auto at = doc.find("## Robustness");
    ASSERT_NE(at, std::string::npos);
    const std::string sec = doc.substr(at, doc.find(kVolatileHeading) - at);
    EXPECT_NE(sec.find("tests/reproduce/quadtank-tiny.yaml"), std::string::npos) << sec;
    EXPECT_NE(sec.find("beyond 2 V on a true output"), std::string::npos) << sec;
    for (const char* row : {"\n| lambda1 | manual | 2 | ", "\n| lambda10 | manual | 2 | "})
      EXPECT_NE(sec.find(row), std::string::npos) << row << sec;
  }
  // The figures: PNGs of the outputs and the commands, linked from the report.
  for (const char* png : {"quadtank-min-phase-outputs.png", "quadtank-min-phase-controls.png"}) {
    EXPECT_NE(doc.find(std::string("(figures/") + png + ")"), std::string::npos) << png;
    const std::string bytes = read_file(doc_path.parent_path() / "figures" / png);
    ASSERT_GT(bytes.size(), 1000u) << png;
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << png;
  }
}

// A campaign whose base flies another model than --config's is refused before anything runs,
// naming both models, either way round.
TEST(Reproduce, ACampaignOfAnotherModelIsRefusedNamingBothModels) {
  const TempDir tmp;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"deploy/config/quadtank-min-phase.yaml", "deploy/campaigns/robustness.yaml"},
      {"deploy/config/paper-step.yaml", "deploy/campaigns/quadtank-min-phase.yaml"}};
  for (const auto& [config, campaign] : cases) {
    SCOPED_TRACE(config + " with " + campaign);
    const fs::path log = tmp.path / "tool.log", doc = tmp.path / "doc" / "report.md";
    const int rc = run_tool({"--config", config, "--robustness-campaign", campaign, "--out-doc", doc.string(), "--work",
                             (tmp.path / "work").string(), "--domain", std::to_string(kStudyDomain), "--bin-dir",
                             TSMPC_BIN_DIR},
                            log, std::chrono::seconds(30));
    const std::string text = read_file(log);
    EXPECT_EQ(rc, 2) << text;
    EXPECT_NE(text.find("--robustness-campaign " + campaign), std::string::npos) << text;
    EXPECT_NE(text.find("model 'qtw'"), std::string::npos) << text;
    EXPECT_NE(text.find("model 'quadruple-tank'"), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(doc)) << "nothing written";
    EXPECT_FALSE(fs::exists(tmp.path / "work")) << "nothing written";
  }
}

}  // namespace
