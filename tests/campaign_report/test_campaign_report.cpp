// The campaign report (common/campaign/report.hpp, `tsmpc-analyze campaign`): statistics against
// hand computation, the Wilson interval against its closed forms and defining equation, the
// survived-mismatch rule, the worst run, the verdict on hand-made statistics, the writers and
// plots, and the command line on databases written here with raw SQL following the schema of
// common/campaign/campaign_db.hpp.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "campaign/report.hpp"
#include "campaign/runner.hpp"
#include "campaign_schema1.hpp"
#include "proc/exit_code.hpp"
#include "proc/process.hpp"

namespace fs = std::filesystem;
namespace cp = tsmpc::campaign;

namespace {

const double kNaN = std::nan("");

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() / ("tsmpc-campaign-report-" + std::string(info ? info->name() : "x") + "-" +
                                         std::to_string(::getpid()) + "-" + std::to_string(rd()));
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

std::string read_text(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

/// A run with every index set to `v` on every channel.
cp::RunRow run(const std::string& tuning, std::int64_t sample, double v, std::map<std::string, double> factors = {}) {
  cp::RunRow r;
  r.tuning = tuning;
  r.sample = sample;
  r.run_key = tuning + "/" + std::to_string(sample);
  r.seed = static_cast<std::uint64_t>(sample) + 100;
  r.factors = std::move(factors);
  r.outputs.assign(3, {v, v, v, v});
  r.inputs.assign(3, {v, v, v});
  r.max_abs_error = v;
  r.steps = 100;
  return r;
}

cp::RunRow failing(cp::RunRow r, const char* how) {
  const std::string h = how;
  if (h == "diverged") {
    r.status = "diverged";
    r.diverged = true;
  } else if (h == "error") {
    r.status = "error";
    r.error = "boom";
  } else if (h == "outside") {
    r.outside = true;
    r.outside_steps = 3;
  } else if (h == "saturated") {
    r.saturated = true;
    r.longest_saturation = 12;
  } else if (h == "not_settled") {
    r.not_settled = true;
  }
  r.failed = true;
  return r;
}

const cp::CampaignModel kQtw = cp::schema1_model();
const cp::IndexId kPrimary = cp::index_id(cp::kMaxAbsError, -1, kQtw);

/// A TuningStats with only what the verdict reads: the failure count and the primary median.
cp::TuningStats stats(const std::string& name, std::size_t fails, std::size_t n, double median) {
  cp::TuningStats t;
  t.name = name;
  t.runs = n;
  t.failures.failed = cp::wilson(fails, n);
  cp::IndexStats s;
  s.id = kPrimary;
  s.q.n = n - fails;
  s.q.median = median;
  t.indexes.push_back(s);
  return t;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Statistics.

TEST(CampaignReport, QuantilesByHand) {
  // Odd count: the middle value; p95 = ceil(0.95*5) = 5th smallest.
  auto q = cp::quantiles({5, 1, 3, 2, 4});
  EXPECT_EQ(q.n, 5u);
  EXPECT_EQ(q.median, 3);
  EXPECT_EQ(q.p95, 5);
  EXPECT_EQ(q.min, 1);
  EXPECT_EQ(q.max, 5);
  // 1..20: median (10 + 11)/2, p95 = ceil(19) = 19th; 1..21: ceil(19.95) = 20th; 1..100: 95th.
  std::vector<double> v;
  for (int i = 20; i >= 1; --i) v.push_back(i);
  q = cp::quantiles(v);
  EXPECT_EQ(q.median, 10.5);
  EXPECT_EQ(q.p95, 19);
  v.push_back(21);
  EXPECT_EQ(cp::quantiles(v).p95, 20);
  EXPECT_EQ(cp::quantiles(v).median, 11);
  std::vector<double> h;
  for (int i = 1; i <= 100; ++i) h.push_back(i);
  EXPECT_EQ(cp::quantiles(h).p95, 95);
  EXPECT_EQ(cp::quantiles({7}).p95, 7);
  EXPECT_TRUE(std::isnan(cp::quantiles({}).median));
  EXPECT_THROW(cp::quantiles({1, kNaN}), std::invalid_argument);
}

TEST(CampaignReport, WilsonIntervalClosedFormsAndDefinition) {
  const double z = cp::kZ95, z2 = z * z;
  // k = 0: [0, z²/(n + z²)]; k = n: [n/(n + z²), 1] (the quadratic's other root is 0 resp. 1).
  auto p = cp::wilson(0, 10);
  EXPECT_EQ(p.lo, 0);
  EXPECT_NEAR(p.hi, z2 / (10 + z2), 1e-15);
  EXPECT_NEAR(p.hi, 0.27753, 1e-5);  // the tabulated value of 0/10
  p = cp::wilson(10, 10);
  EXPECT_EQ(p.hi, 1);
  EXPECT_NEAR(p.lo, 10 / (10 + z2), 1e-15);
  // 5 of 10: 0.2366-0.7634 (tabulated).
  p = cp::wilson(5, 10);
  EXPECT_EQ(p.rate, 0.5);
  EXPECT_NEAR(p.lo, 0.23659, 1e-5);
  EXPECT_NEAR(p.hi, 0.76341, 1e-5);
  // Any k, n: both bounds solve the defining equation (p̂ - p)² = z² p (1 - p) / n.
  for (auto [k, n] : {std::pair{1, 10}, std::pair{3, 40}, std::pair{17, 23}, std::pair{1, 1000}}) {
    p = cp::wilson(static_cast<std::size_t>(k), static_cast<std::size_t>(n));
    const double ph = static_cast<double>(k) / n;
    for (double b : {p.lo, p.hi}) EXPECT_NEAR((ph - b) * (ph - b), z2 * b * (1 - b) / n, 1e-14) << k << "/" << n;
    EXPECT_LT(p.lo, ph);
    EXPECT_GT(p.hi, ph);
  }
  p = cp::wilson(0, 0);
  EXPECT_TRUE(std::isnan(p.rate));
  EXPECT_EQ(p.lo, 0);
  EXPECT_EQ(p.hi, 1);
  EXPECT_THROW(cp::wilson(3, 2), std::invalid_argument);

  EXPECT_TRUE(cp::separated_below(cp::wilson(0, 50), cp::wilson(20, 50)));   // [0, 7.1] vs [27.6, 53.9] %
  EXPECT_FALSE(cp::separated_below(cp::wilson(2, 10), cp::wilson(5, 10)));  // overlap
  EXPECT_FALSE(cp::separated_below(cp::wilson(20, 50), cp::wilson(0, 50)));
  EXPECT_FALSE(cp::separated_below(cp::wilson(0, 0), cp::wilson(5, 5)));    // no runs: no claim
}

TEST(CampaignReport, IndexIds) {
  EXPECT_EQ(cp::parse_index_id("ST.theta", kQtw).channel, 1);
  EXPECT_EQ(cp::parse_index_id("ST.theta", kQtw).index, "ST");
  EXPECT_EQ(cp::parse_index_id("max_abs_error", kQtw).channel, -1);
  // The control indexes are per input, named by the input.
  EXPECT_EQ(cp::parse_index_id("CEE.tau_psi", kQtw).name(), "CEE.tau_psi");
  EXPECT_EQ(cp::parse_index_id("CEE.tau_psi", kQtw).channel, 2);
  try {
    cp::parse_index_id("CEE.psi", kQtw);
    FAIL() << "CEE.psi accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("the inputs of model 'qtw' are tau_phi tau_theta tau_psi"), std::string::npos)
        << e.what();
  }
  try {
    cp::parse_index_id("SDI.phi", kQtw);
    FAIL() << "SDI.phi accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'SDI.phi'"), std::string::npos);
  }
  EXPECT_THROW(cp::parse_index_id("RT.roll", kQtw), std::invalid_argument);
  EXPECT_EQ(cp::all_index_ids(kQtw).size(), 7u * 3 + 1);
  cp::RunRow r = run("a", 0, 1);
  r.inputs[2].cse = 42;
  r.outputs[1].ov = 7;
  EXPECT_EQ(cp::index_of(r, cp::parse_index_id("CSE.tau_psi", kQtw)), 42);
  EXPECT_EQ(cp::index_of(r, cp::parse_index_id("OV.theta", kQtw)), 7);
  // Units from the model's channels.
  EXPECT_EQ(cp::parse_index_id("SE.psi", kQtw).unit, "rad");
  EXPECT_EQ(cp::parse_index_id("VARU.tau_phi", kQtw).unit, "(N m)²");
  EXPECT_EQ(cp::parse_index_id("CSE.tau_phi", kQtw).unit, "(N m)² s");
  EXPECT_EQ(cp::parse_index_id("max_abs_error", kQtw).unit, "rad");
  // A model of one output and two inputs: 4 + 2 * 3 + 1 ids, and max_abs_error's unit is the
  // output's; mixed output units have none.
  cp::CampaignModel m{"m", {{"level", "V"}}, {{"v1", "V"}, {"v2", ""}}};
  const auto ids = cp::all_index_ids(m);
  EXPECT_EQ(ids.size(), 4u + 2 * 3 + 1);
  EXPECT_EQ(ids[0].name(), "RT.level");
  EXPECT_EQ(ids[4].name(), "VARU.v1");
  EXPECT_EQ(ids[5].name(), "VARU.v2");
  EXPECT_EQ(cp::parse_index_id("SE.level", m).unit, "V");
  EXPECT_EQ(cp::parse_index_id("VARU.v1", m).unit, "V²");
  EXPECT_EQ(cp::parse_index_id("CEE.v2", m).unit, "s");
  EXPECT_EQ(cp::parse_index_id("max_abs_error", m).unit, "V");
  EXPECT_THROW(cp::parse_index_id("RT.v1", m), std::invalid_argument);
  EXPECT_THROW(cp::index_id("ST", 1, m), std::invalid_argument);
  m.outputs.push_back({"angle", "rad"});
  EXPECT_EQ(cp::parse_index_id("max_abs_error", m).unit, "");
}

TEST(CampaignReport, TuningStatisticsByHand) {
  // Five analysed runs (values 1..5, one with ST undefined on every channel), one diverged
  // (value 1000, must not count), one not settled (value 6, counts: status ok), one error.
  std::vector<cp::RunRow> runs;
  for (int i = 1; i <= 5; ++i) runs.push_back(run("t", i, i));
  for (auto& c : runs[1].outputs) c.st = kNaN;
  runs.push_back(failing(run("t", 6, 1000), "diverged"));
  runs.push_back(failing(run("t", 7, 6), "not_settled"));
  runs.push_back(failing(run("t", 8, 2000), "error"));
  const cp::TuningStats t = cp::tuning_stats("t", runs, {}, kPrimary, kQtw);
  EXPECT_EQ(t.runs, 8u);
  EXPECT_EQ(t.analysed, 6u);
  const cp::IndexStats* rt = t.find(cp::index_id("RT", 0, kQtw));
  ASSERT_NE(rt, nullptr);
  EXPECT_EQ(rt->q.n, 6u);  // 1..6
  EXPECT_EQ(rt->undefined, 0u);
  EXPECT_EQ(rt->q.median, 3.5);
  EXPECT_EQ(rt->q.p95, 6);  // ceil(5.7) = 6th
  EXPECT_EQ(rt->worst, 6);
  const cp::IndexStats* st = t.find(cp::index_id("ST", 2, kQtw));
  EXPECT_EQ(st->q.n, 5u);  // 1, 3, 4, 5, 6
  EXPECT_EQ(st->undefined, 1u);
  EXPECT_EQ(st->q.median, 4);
  EXPECT_EQ(st->worst, 6);
  // Failures over all 8 runs.
  EXPECT_EQ(t.failures.failed.k, 3u);
  EXPECT_EQ(t.failures.failed.n, 8u);
  EXPECT_EQ(t.failures.diverged.k, 1u);
  EXPECT_EQ(t.failures.not_settled.k, 1u);
  EXPECT_EQ(t.failures.error.k, 1u);
  EXPECT_EQ(t.failures.outside.k, 0u);
  EXPECT_DOUBLE_EQ(t.failures.failed.rate, 3.0 / 8);
  // Worst run: the diverged or errored ones first (run_key order between them).
  EXPECT_EQ(t.worst_run, "t/8");
}

TEST(CampaignReport, FailedFlagIsNotTheOnlySource) {
  cp::RunRow r = run("t", 0, 1);
  EXPECT_FALSE(cp::failed(r));
  r.status = "error";
  EXPECT_TRUE(cp::failed(r));  // even with failed = false in the row
  r = run("t", 0, 1);
  r.diverged = true;
  EXPECT_TRUE(cp::failed(r));
}

TEST(CampaignReport, WorstRunOrder) {
  std::vector<cp::RunRow> runs{run("t", 0, 3), run("t", 1, 9), run("t", 2, 5)};
  EXPECT_EQ(*cp::worst_run(runs, kPrimary), 1u);  // largest primary
  runs[0] = failing(runs[0], "saturated");
  EXPECT_EQ(*cp::worst_run(runs, kPrimary), 0u);  // a failed run before any ok one
  runs[2] = failing(runs[2], "diverged");
  EXPECT_EQ(*cp::worst_run(runs, kPrimary), 2u);  // a diverged one before every other failure
  runs[1].max_abs_error = kNaN;
  runs[1] = failing(runs[1], "diverged");
  EXPECT_EQ(*cp::worst_run(runs, kPrimary), 2u);  // within a group, a defined value before NaN
  EXPECT_FALSE(cp::worst_run({}, kPrimary).has_value());
}

TEST(CampaignReport, LargestMismatchSurvived) {
  const std::string f = "plant.scale.Ixx";
  auto at = [&](int s, double scale, bool fail) {
    cp::RunRow r = run("t", s, 1, {{f, scale}});
    return fail ? failing(r, "not_settled") : r;
  };
  // |s - 1|: 0.05 ok, 0.1 ok, 0.2 ok, 0.25 FAIL, 0.3 ok: survived 0.2, first failure 0.25.
  std::vector<cp::RunRow> runs{at(0, 1.05, false), at(1, 0.9, false), at(2, 1.2, false), at(3, 0.75, true),
                               at(4, 1.3, false)};
  auto m = cp::mismatch_survival(runs, f);
  EXPECT_EQ(m.runs, 5u);
  EXPECT_NEAR(m.survived, 0.2, 1e-15);
  EXPECT_NEAR(m.first_failure, 0.25, 1e-15);
  EXPECT_NEAR(m.max_tested, 0.3, 1e-15);
  EXPECT_FALSE(m.all_survived);
  // No failure: survived = the largest tested, flagged as a lower bound.
  runs[3] = at(3, 0.75, false);
  m = cp::mismatch_survival(runs, f);
  EXPECT_TRUE(m.all_survived);
  EXPECT_NEAR(m.survived, 0.3, 1e-15);
  EXPECT_TRUE(std::isnan(m.first_failure));
  // The smallest tested deviation fails: nothing survived.
  runs[0] = at(0, 1.05, true);
  m = cp::mismatch_survival(runs, f);
  EXPECT_TRUE(std::isnan(m.survived));
  EXPECT_NEAR(m.first_failure, 0.05, 1e-15);
  // A diverged or errored run fails too; a run without the factor is ignored.
  runs = {at(0, 1.1, false), failing(run("t", 1, 1, {{f, 0.8}}), "error"), run("t", 2, 1)};
  m = cp::mismatch_survival(runs, f);
  EXPECT_EQ(m.runs, 2u);
  EXPECT_NEAR(m.survived, 0.1, 1e-15);
  // Grid levels a few ulps apart (|(0.7 + 0.1) - 1| > 0.2 > |(0.7 + 0.5) - 1|) are the same level:
  // the failure at 0.8 takes 1.2 with it.
  runs = {at(0, 0.7 + 0.1, true), at(1, 0.7 + 0.5, false), at(2, 1.1, false)};
  ASSERT_GT(std::abs(runs[0].factors[f] - 1), std::abs(runs[1].factors[f] - 1));
  m = cp::mismatch_survival(runs, f);
  EXPECT_NEAR(m.survived, 0.1, 1e-12);
  runs = {run("t", 0, 1, {{f, kNaN}})};
  EXPECT_THROW(cp::mismatch_survival(runs, f), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// The verdict on hand-made statistics.

TEST(CampaignReport, VerdictByFailureRateWhenIntervalsSeparate) {
  // 0/50 [0, 7.1 %] lies below 20/50 [27.6, 53.9 %] and 30/50: decided by the failure rate even
  // though its median is the worst.
  const auto v = cp::decide({stats("a", 20, 50, 0.01), stats("b", 0, 50, 0.5), stats("c", 30, 50, 0.02)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::failure_rate);
  ASSERT_EQ(v.winners.size(), 1u);
  EXPECT_EQ(v.winners[0], "b");
  EXPECT_NE(v.text.find("**b**"), std::string::npos) << v.text;
  EXPECT_NE(v.text.find("0 of 50"), std::string::npos) << v.text;
  EXPECT_NE(v.text.find("20 of 50"), std::string::npos) << v.text;
}

TEST(CampaignReport, VerdictByPrimaryMedianWhenIntervalsOverlap) {
  // 2/10 and 4/10 overlap; the lower failure rate does not decide, the median does: b.
  auto v = cp::decide({stats("a", 2, 10, 0.03), stats("b", 4, 10, 0.02)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::primary_median);
  ASSERT_EQ(v.winners.size(), 1u);
  EXPECT_EQ(v.winners[0], "b");
  EXPECT_EQ(v.contenders, (std::vector<std::string>{"a", "b"}));
  EXPECT_NE(v.text.find("do not separate"), std::string::npos) << v.text;
  EXPECT_NE(v.text.find("0.02"), std::string::npos) << v.text;
  EXPECT_NE(v.text.find("0.03"), std::string::npos) << v.text;
  // A third tuning whose interval lies above the lowest one's is left out, even with the best median.
  v = cp::decide({stats("a", 0, 40, 0.03), stats("b", 2, 40, 0.02), stats("c", 25, 40, 0.001)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::primary_median);
  EXPECT_EQ(v.winners, (std::vector<std::string>{"b"}));
  EXPECT_EQ(v.contenders, (std::vector<std::string>{"a", "b"}));
  EXPECT_NE(v.text.find("not considered further"), std::string::npos) << v.text;
}

TEST(CampaignReport, VerdictTiesAreStated) {
  auto v = cp::decide({stats("a", 1, 10, 0.02), stats("b", 1, 10, 0.02 * (1 + 1e-12)), stats("c", 2, 10, 0.05)},
                      kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::tie);
  EXPECT_EQ(v.winners, (std::vector<std::string>{"a", "b"}));
  EXPECT_NE(v.text.find("tie"), std::string::npos) << v.text;
  EXPECT_NE(v.text.find("**a** 0.02"), std::string::npos) << v.text;
  EXPECT_NE(v.text.find("against 0.05 rad for c"), std::string::npos) << v.text;
  // Equal failure rates, equal intervals, the median decides.
  v = cp::decide({stats("a", 0, 30, 0.05), stats("b", 0, 30, 0.04)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::primary_median);
  EXPECT_EQ(v.winners, (std::vector<std::string>{"b"}));
}

TEST(CampaignReport, VerdictWithoutComparison) {
  auto v = cp::decide({stats("a", 1, 10, 0.02)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::none);
  EXPECT_TRUE(v.winners.empty());
  EXPECT_NE(v.text.find("nothing to compare"), std::string::npos);
  // Every run of both failed so no median is defined: no winner.
  v = cp::decide({stats("a", 10, 10, kNaN), stats("b", 10, 10, kNaN)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::none);
  EXPECT_TRUE(v.winners.empty());
  // A tuning without runs is not a contender.
  v = cp::decide({stats("a", 0, 20, 0.02), stats("b", 0, 0, kNaN)}, kPrimary);
  EXPECT_EQ(v.basis, cp::Verdict::Basis::none);
}

// ---------------------------------------------------------------------------------------------
// The report, its writers and plots.

namespace {

cp::CampaignInfo info_for_paper_step() {
  cp::CampaignInfo info;
  info.meta = {{"schema_version", "1"},
               {"file", "robustness.yaml"},
               {"file_text", "name: t\n"},
               {"file_hash", std::string(64, 'a')},
               {"base_scenario", std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml"},
               {"base_text", read_text(std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml")},
               {"samples", "6"},
               {"sampling", "lhs"},
               {"seed", "1"},
               {"created_at", "2026-12-21T00:00:00Z"}};
  info.model = kQtw;
  const std::string lambda1 =
      "method: manual\nregions:\n"
      "  - {region: 1, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}\n  - {region: 2, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}\n"
      "  - {region: 3, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}\n  - {region: 4, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}\n";
  info.tunings_yaml = {{"lambda1", lambda1}, {"other", lambda1}};
  info.tunings_method = {{"lambda1", "manual"}, {"other", "manual"}};
  return info;
}

std::vector<cp::RunRow> hand_runs() {
  std::vector<cp::RunRow> runs;
  for (int s = 0; s < 6; ++s) {
    const std::map<std::string, double> f{{"plant.scale.Ixx", 0.7 + 0.1 * s}, {"disturbances[0].sigma", 0.5 * s}};
    runs.push_back(run("lambda1", s, 0.01 * (s + 1), f));
    runs.push_back(s == 5 ? failing(run("other", s, 0.5, f), "diverged") : run("other", s, 0.02 * (s + 1), f));
  }
  runs[2] = failing(runs[2], "saturated");  // lambda1/1, Ixx 0.8
  return runs;
}

bool is_png(const fs::path& p) { return read_text(p).rfind("\x89PNG\r\n\x1a\n", 0) == 0; }

}  // namespace

TEST(CampaignReport, BuildReportAndNominalSdi) {
  const cp::CampaignReport rep = cp::build_report(info_for_paper_step(), hand_runs());
  ASSERT_EQ(rep.tunings.size(), 2u);
  EXPECT_EQ(rep.factors, (std::vector<std::string>{"disturbances[0].sigma", "plant.scale.Ixx"}));
  EXPECT_EQ(rep.mismatch_factors, (std::vector<std::string>{"plant.scale.Ixx"}));
  EXPECT_EQ(rep.varied_factors, rep.factors);
  {  // A factor held at one value is listed but not plotted against.
    auto runs = hand_runs();
    for (auto& r : runs) r.factors["sensors.noise_sigma"] = 0.0;
    const auto held = cp::build_report(info_for_paper_step(), runs);
    EXPECT_EQ(held.factors.size(), 3u);
    EXPECT_EQ(held.varied_factors, rep.factors);
    const auto files = cp::plot_files(held);
    EXPECT_EQ(std::count(files.begin(), files.end(), "vs_sensors.noise_sigma.png"), 0);
    EXPECT_EQ(std::count(files.begin(), files.end(), "vs_plant.scale.Ixx.png"), 1);
  }
  const auto& a = rep.tunings[0];
  EXPECT_EQ(a.name, "lambda1");
  EXPECT_EQ(a.method, "manual");
  // lambda = 1 at (5, 29) on paper-step: SDI 29.0311 % (docs/analysis.md's run report).
  EXPECT_NEAR(a.nominal_sdi, 29.0311, 5e-4);
  // lambda1 fails at Ixx 0.8 (|s - 1| = 0.2): survived 0.1 (Ixx 0.9 and 1.1, 1.0 is 0).
  ASSERT_EQ(a.mismatch.size(), 1u);
  EXPECT_NEAR(a.mismatch[0].survived, 0.1, 1e-12);
  EXPECT_NEAR(a.mismatch[0].first_failure, 0.2, 1e-12);
  // other diverges at Ixx 1.2 only.
  EXPECT_NEAR(rep.tunings[1].mismatch[0].survived, 0.1, 1e-12);
  EXPECT_EQ(rep.tunings[1].worst_run, "other/5");
  EXPECT_EQ(rep.tunings[1].analysed, 5u);
  // 1/6 each: intervals overlap; medians of max_abs_error: lambda1 over all six (saturated is a
  // failure, not a divergence) {.01, ..., .06}: 0.035; other over five {.02, ..., .10}: 0.06.
  EXPECT_NEAR(a.find(kPrimary)->q.median, 0.035, 1e-15);
  EXPECT_NEAR(rep.tunings[1].find(kPrimary)->q.median, 0.06, 1e-15);
  EXPECT_EQ(rep.verdict.basis, cp::Verdict::Basis::primary_median);
  EXPECT_EQ(rep.verdict.winners, (std::vector<std::string>{"lambda1"}));
}

TEST(CampaignReport, WritersAndPlotsProduceTheFiles) {
  TempDir tmp;
  const cp::CampaignReport rep = cp::build_report(info_for_paper_step(), hand_runs());
  std::ostringstream md;
  cp::write_markdown(md, rep);
  const std::string text = md.str();
  for (const char* s : {"## Verdict", "## Failures", "## Largest mismatch survived", "## Indexes", "| RT.phi |",
                        "| max_abs_error |", "![box_RT.png](box_RT.png)", "--trajectories", "**lambda1**"})
    EXPECT_NE(text.find(s), std::string::npos) << s;
  cp::write_indexes_csv(tmp.path() / "indexes.csv", rep);
  cp::write_failures_csv(tmp.path() / "failures.csv", rep);
  cp::write_mismatch_csv(tmp.path() / "mismatch.csv", rep);
  cp::write_json(tmp.path() / "campaign.json", rep);
  const std::string idx = read_text(tmp.path() / "indexes.csv");
  EXPECT_EQ(std::count(idx.begin(), idx.end(), '\n'), 1 + 2 * 22);
  EXPECT_NE(idx.find("lambda1,max_abs_error,,6,0,0.035"), std::string::npos) << idx;
  const std::string fl = read_text(tmp.path() / "failures.csv");
  EXPECT_NE(fl.find("other,diverged,1,6,"), std::string::npos) << fl;
  const std::string mm = read_text(tmp.path() / "mismatch.csv");
  EXPECT_NE(mm.find("lambda1,plant.scale.Ixx,6,"), std::string::npos) << mm;
  const auto j = nlohmann::json::parse(read_text(tmp.path() / "campaign.json"));
  EXPECT_EQ(j["verdict"]["basis"], "primary_median");
  EXPECT_EQ(j["tunings"][1]["failures"]["diverged"]["k"], 1);
  EXPECT_NEAR(j["tunings"][0]["indexes"]["max_abs_error"]["median"].get<double>(), 0.035, 1e-15);

  const auto files = cp::plot_campaign(rep, nullptr, tmp.path() / "plots", {400, 300, "gnuplot"});
  // 8 box plots + 2 factors; no reader, so no trajectory.
  ASSERT_EQ(files.size(), 10u);
  for (const auto& f : files) EXPECT_TRUE(is_png(f)) << f;
  EXPECT_TRUE(fs::exists(tmp.path() / "plots" / "vs_disturbances_0_.sigma.png"));
}

// ---------------------------------------------------------------------------------------------
// The command line on databases written with raw SQL (campaign_db.hpp's schema).

namespace {

using tsmpc::test::sqlite_exec;

std::string sq(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("''") : std::string(1, c);
  return o + "'";
}

/// A campaign database of `runs`, with trajectories for those in `with_traj`, in schema 1
/// (campaign_schema1.hpp), which is still read.
fs::path write_campaign_db(const fs::path& file, const cp::CampaignInfo& info, const std::vector<cp::RunRow>& runs,
                           const std::vector<std::string>& with_traj = {}) {
  sqlite3* db = nullptr;
  if (sqlite3_open(file.c_str(), &db) != SQLITE_OK) throw std::runtime_error("open " + file.string());
  sqlite_exec(db, tsmpc::test::schema1_sql());
  for (const auto& [k, v] : info.meta) sqlite_exec(db, "INSERT INTO campaign VALUES(" + sq(k) + "," + sq(v) + ");");
  for (const auto& [k, v] : info.tunings_yaml)
    sqlite_exec(db, "INSERT INTO tunings VALUES(" + sq(k) + "," + sq(info.tunings_method.at(k)) + "," + sq(v) + ");");
  auto n = [](double v) {
    if (!std::isfinite(v)) return std::string("NULL");
    std::ostringstream o;
    o.precision(17);
    o << v;
    return o.str();
  };
  for (const auto& r : runs) {
    nlohmann::json f = nlohmann::json::object();
    for (const auto& [k, v] : r.factors) f[k] = v;
    std::string vals = sq(r.run_key) + "," + sq(r.tuning) + "," + std::to_string(r.sample) + "," +
                       std::to_string(r.seed) + "," + sq(f.dump()) + "," + sq(r.status) + "," +
                       std::to_string(r.diverged) + "," + std::to_string(r.outside) + "," + std::to_string(r.saturated) +
                       "," + std::to_string(r.not_settled) + "," + std::to_string(r.failed) + "," +
                       std::to_string(r.outside_steps) + "," + std::to_string(r.longest_saturation) + "," +
                       std::to_string(r.steps);
    for (std::size_t c = 0; c < 3; ++c) {
      const cp::OutputIndexes& o = r.outputs.at(c);
      const cp::InputIndexes& i = r.inputs.at(c);
      for (double v : {o.rt, o.st, o.ov, o.se, i.varu, i.cse, i.cee}) vals += "," + n(v);
    }
    vals += "," + n(r.max_abs_error) + "," + n(r.wall_us) + "," + sq(r.error);
    sqlite_exec(db, "INSERT INTO runs VALUES(" + vals + ");");
  }
  for (const auto& key : with_traj)
    for (int k = 0; k < 50; ++k) {
      const double t = 0.1 * k, y = 1 - std::exp(-t);
      std::string v = sq(key) + "," + std::to_string(k) + "," + n(t);
      for (int rep = 0; rep < 2; ++rep)
        for (int c = 0; c < 3; ++c) v += "," + n(y * (0.5 + 0.2 * c) + 0.001 * rep);
      for (int c = 0; c < 3; ++c) v += "," + n(0.5 + 0.2 * c);
      for (int c = 0; c < 3; ++c) v += "," + n(0.01 * std::exp(-t));
      for (int c = 0; c < 3; ++c) v += "," + n(0.001 * std::sin(t + c));
      sqlite_exec(db, "INSERT INTO trajectories VALUES(" + v + ");");
    }
  sqlite3_close(db);
  return file;
}

struct ToolRun {
  int rc;
  std::string out, err;
};

ToolRun analyze(const TempDir& tmp, const std::vector<std::string>& args) {
  tsmpc::proc::Options o;
  o.argv = {TSMPC_ANALYZE_EXE};
  o.argv.insert(o.argv.end(), args.begin(), args.end());
  o.out = tsmpc::proc::Stream::file(tmp.path() / "tool.out");
  o.err = tsmpc::proc::Stream::file(tmp.path() / "tool.err");
  const auto r = tsmpc::proc::run(o);
  return {r.exit.code(), read_text(tmp.path() / "tool.out"), read_text(tmp.path() / "tool.err")};
}

}  // namespace

TEST(CampaignReport, CliWritesEveryOutput) {
  TempDir tmp;
  const auto runs = hand_runs();
  const fs::path db = write_campaign_db(tmp.path() / "c.db", info_for_paper_step(), runs, {"lambda1/1", "other/5"});
  const fs::path out = tmp.path() / "out";
  const auto r = analyze(tmp, {"--width", "400", "--height", "300", "campaign", db.string(), "--out", out.string()});
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("## Verdict"), std::string::npos);
  for (const char* f : {"campaign.md", "indexes.csv", "failures.csv", "mismatch.csv", "campaign.json",
                        "box_RT.png", "box_max_abs_error.png", "vs_plant.scale.Ixx.png", "worst_lambda1.png",
                        "worst_other.png"})
    EXPECT_TRUE(fs::exists(out / f)) << f << "\n" << r.err;
  EXPECT_TRUE(is_png(out / "worst_other.png"));
  EXPECT_EQ(read_text(out / "campaign.md"), r.out);
  // The numbers of the file are the library's.
  const auto j = nlohmann::json::parse(read_text(out / "campaign.json"));
  EXPECT_NEAR(j["tunings"][0]["indexes"]["max_abs_error"]["median"].get<double>(), 0.035, 1e-15);
  // --primary changes the index the verdict uses; a bad one is a usage error naming it.
  const auto p = analyze(tmp, {"campaign", db.string(), "--out", (tmp.path() / "o2").string(), "--primary", "RT.psi"});
  EXPECT_EQ(p.rc, 0) << p.err;
  EXPECT_NE(p.out.find("median of RT.psi"), std::string::npos);
  const auto bad = analyze(tmp, {"campaign", db.string(), "--out", (tmp.path() / "o3").string(), "--primary", "XX"});
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.err.find("'XX'"), std::string::npos) << bad.err;
}

// A campaign database handed to the run tools: they say what it is and which command reads it.
TEST(CampaignReport, RunToolsNameACampaignDatabaseAndTheCommandForIt) {
  TempDir tmp;
  const fs::path db = write_campaign_db(tmp.path() / "c.db", info_for_paper_step(), hand_runs());
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"report", db.string()}, {"simulate", std::string(TSMPC_SOURCE_DIR) +
                                                                          "/deploy/config/paper-step.yaml", "--db", db.string()}}) {
    const auto r = analyze(tmp, args);
    EXPECT_EQ(r.rc, 2) << args[0];
    EXPECT_NE(r.err.find(db.string() + ": a campaign database (tsmpc-campaign), not a run database: read it with "
                                       "`tsmpc-analyze campaign " + db.string() + "`"),
              std::string::npos)
        << r.err;
  }
}

TEST(CampaignReport, CliRefusesBadInputsNamingThem) {
  TempDir tmp;
  const fs::path missing = tmp.path() / "missing.db";
  auto r = analyze(tmp, {"campaign", missing.string(), "--out", (tmp.path() / "o").string()});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "o"));

  // An SQLite file that is not a campaign database (a table of its own, user_version 0).
  const fs::path other = tmp.path() / "other.db";
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(other.c_str(), &db), SQLITE_OK);
    sqlite_exec(db, "CREATE TABLE x(a INTEGER); INSERT INTO x VALUES(1);");
    sqlite3_close(db);
  }
  r = analyze(tmp, {"campaign", other.string(), "--out", (tmp.path() / "o").string()});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(other.string()), std::string::npos) << r.err;

  // A text file.
  const fs::path text = tmp.path() / "notes.db";
  std::ofstream(text) << "not a database\n";
  r = analyze(tmp, {"campaign", text.string(), "--out", (tmp.path() / "o").string()});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(text.string()), std::string::npos) << r.err;

  // A campaign database without runs: nothing to analyse.
  const fs::path empty = write_campaign_db(tmp.path() / "empty.db", info_for_paper_step(), {});
  r = analyze(tmp, {"campaign", empty.string(), "--out", (tmp.path() / "o").string()});
  EXPECT_EQ(r.rc, tsmpc::to_int(tsmpc::ExitCode::no_data));
  EXPECT_NE(r.err.find(empty.string()), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "o"));

  // Output onto the input: refused, the database unchanged.
  const fs::path db = write_campaign_db(tmp.path() / "c.db", info_for_paper_step(), hand_runs());
  const std::string before = read_text(db);
  r = analyze(tmp, {"campaign", db.string(), "--out", db.string()});
  EXPECT_EQ(r.rc, tsmpc::to_int(tsmpc::ExitCode::bad_input));
  EXPECT_EQ(read_text(db), before);
}

TEST(CampaignReport, CliMergesShardsAndRefusesBadOnes) {
  TempDir tmp;
  const auto all = hand_runs();
  std::vector<cp::RunRow> odd, even;
  for (const auto& r : all) (r.sample % 2 ? odd : even).push_back(r);
  const cp::CampaignInfo info = info_for_paper_step();
  const fs::path a = write_campaign_db(tmp.path() / "a.db", info, even, {"lambda1/0"});
  const fs::path b = write_campaign_db(tmp.path() / "b.db", info, odd);
  const fs::path out = tmp.path() / "merged.db";
  auto r = analyze(tmp, {"merge", out.string(), a.string(), b.string()});
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find(std::to_string(all.size()) + " runs added"), std::string::npos) << r.out;
  {
    const cp::CampaignReader merged(out);
    const auto runs = merged.runs();
    ASSERT_EQ(runs.size(), all.size());
    EXPECT_EQ(merged.trajectory("lambda1/0").size(), 50u);
    // The merged database reports as the hand-made runs do.
    const auto rep = cp::analyze_campaign(merged);
    EXPECT_NEAR(rep.tunings[0].find(kPrimary)->q.median, 0.035, 1e-15);
  }
  // A missing shard: named, exit 2, nothing created.
  const fs::path missing = tmp.path() / "c.db", out2 = tmp.path() / "merged2.db";
  r = analyze(tmp, {"merge", out2.string(), a.string(), missing.string()});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out2));
  // A shard of another campaign (another file hash): refused, the output unchanged.
  cp::CampaignInfo other = info;
  other.meta["file_hash"] = std::string(64, 'b');
  const fs::path c = write_campaign_db(tmp.path() / "other.db", other, odd);
  const std::string before = read_text(out);
  r = analyze(tmp, {"merge", out.string(), c.string()});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(c.string()), std::string::npos) << r.err;
  EXPECT_EQ(read_text(out), before);
  // The output onto an input: bad input.
  r = analyze(tmp, {"merge", a.string(), b.string(), a.string()});
  EXPECT_EQ(r.rc, tsmpc::to_int(tsmpc::ExitCode::bad_input));
}

// ---------------------------------------------------------------------------------------------
// Campaigns of other models: labelled by the model's outputs and inputs.

TEST(CampaignReport, ACampaignOfAnotherModelIsLabelledByItsChannels) {
  TempDir tmp;
  const fs::path file = tmp.path() / "pair.yaml";
  std::ofstream(file) << "name: pair\nbase: " << TSMPC_SOURCE_DIR << "/tests/models/duffing-pair-step.yaml\n"
                      << "seed: 2\nsamples: 3\nfactors:\n  plant.scale.k3: {range: [0.5, 1.5]}\n"
                         "tunings:\n  - {name: soft, lambda: 0.2, nc: 4, np: 20}\n"
                         "  - {name: stiff, lambda: [1.0, 2.0], nc: 4, np: 20}\n";
  cp::RunOptions ro;
  ro.out = tmp.path() / "pair.db";
  ro.jobs = 2;
  ro.trajectories = true;
  ASSERT_TRUE(cp::run_campaign(cp::load_campaign(file), ro).complete);
  const fs::path out = tmp.path() / "out";
  const auto r = analyze(tmp, {"--width", "400", "--height", "300", "campaign", ro.out.string(), "--out", out.string()});
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char* s : {"model 'duffing-pair' (2 outputs: position1, position2; 2 inputs: f1, f2)",
                        "RT, ST, OV and SE per output (position1 [m], position2 [m]), VARU, CSE and CEE per input (f1 [N], f2 [N])",
                        "| RT.position1 | s |", "| SE.position2 | m |", "| VARU.f2 | N² |", "| CSE.f1 | N² s |",
                        "| max_abs_error | m |"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s;
  for (const char* s : {"phi", "theta", "psi", "rad", "N m", "tau_"}) EXPECT_EQ(r.out.find(s), std::string::npos) << s;
  // The nominal SDI is computed from the model text the campaign recorded.
  EXPECT_EQ(r.err.find("nominal SDI"), std::string::npos) << r.err;
  const std::string idx = read_text(out / "indexes.csv");
  EXPECT_EQ(std::count(idx.begin(), idx.end(), '\n'), 1 + 2 * (4 * 2 + 3 * 2 + 1)) << idx;
  EXPECT_NE(idx.find("soft,SE,position2,3,"), std::string::npos) << idx;
  EXPECT_NE(idx.find("stiff,CEE,f2,3,"), std::string::npos) << idx;
  for (const char* f : {"box_RT.png", "box_CEE.png", "vs_plant.scale.k3.png", "worst_soft.png", "worst_stiff.png"})
    EXPECT_TRUE(is_png(out / f)) << f;
  // --primary names the model's channels.
  const auto p = analyze(tmp, {"campaign", ro.out.string(), "--out", (tmp.path() / "o2").string(), "--primary", "ST.position2"});
  EXPECT_EQ(p.rc, 0) << p.err;
  EXPECT_NE(p.out.find("median of ST.position2"), std::string::npos);
  const auto bad = analyze(tmp, {"campaign", ro.out.string(), "--out", (tmp.path() / "o3").string(), "--primary", "ST.theta"});
  EXPECT_EQ(bad.rc, tsmpc::to_int(tsmpc::ExitCode::bad_input));
  EXPECT_NE(bad.err.find("the outputs of model 'duffing-pair' are position1 position2"), std::string::npos) << bad.err;
}

TEST(CampaignReport, PlotsOfAModelWithMoreInputsThanOutputs) {
  TempDir tmp;
  const cp::CampaignModel m{"tank", {{"level", "cm"}}, {{"pump", "V"}, {"valve", ""}}};
  std::map<std::string, std::string> meta{{"file_hash", std::string(64, 'c')}, {"base_text", ""}, {"samples", "4"}};
  cp::put_model(meta, m);
  const fs::path file = tmp.path() / "tank.db";
  {
    cp::CampaignWriter w(file, meta);
    std::vector<cp::RunRow> rows;
    std::vector<std::vector<cp::TrajectoryRow>> trajs;
    for (int s = 0; s < 4; ++s)
      for (const char* t : {"a", "b"}) {
        cp::RunRow r = run(t, s, 0.1 * (s + 1) * (t[0] == 'a' ? 1 : 2), {{"plant.scale.k", 0.8 + 0.1 * s}});
        r.outputs.resize(1);
        r.inputs.resize(2);
        rows.push_back(r);
        std::vector<cp::TrajectoryRow> traj;
        for (int k = 0; k < 20; ++k)
          traj.push_back({k, 0.5 * k, {1 - std::exp(-0.1 * k)}, {1.01 - std::exp(-0.1 * k)}, {1}, {0.5, 0.2}, {0.01, 0}});
        trajs.push_back(traj);
      }
    // A row sized for another model is refused by name.
    cp::RunRow wrong = rows[0];
    wrong.run_key = "a/99";
    wrong.outputs.resize(3);
    try {
      w.write({wrong});
      FAIL() << "a 3-output row accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("run a/99: 3 outputs and 2 inputs for a database of model 'tank'"),
                std::string::npos)
          << e.what();
    }
    w.write(rows, trajs);
  }
  const cp::CampaignReader reader(file);
  EXPECT_EQ(reader.model(), m);
  EXPECT_EQ(reader.trajectory("b/3").at(7).u, (std::vector<double>{0.5, 0.2}));
  const auto rep = cp::analyze_campaign(reader);
  EXPECT_EQ(rep.tunings[0].indexes.size(), 4u * 1 + 3 * 2 + 1);
  EXPECT_NE(rep.tunings[0].find(cp::parse_index_id("CSE.valve", m)), nullptr);
  const auto files = cp::plot_campaign(rep, &reader, tmp.path() / "plots", {400, 300, "gnuplot"});
  // 8 box plots, 1 factor, 2 worst runs (one output row beside two input rows).
  ASSERT_EQ(files.size(), 11u);
  for (const auto& f : files) EXPECT_TRUE(is_png(f)) << f;
}
