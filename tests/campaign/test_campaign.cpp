// Campaigns: sampling, factor application, the campaign file's errors, the runner's flags and
// indexes, resumability (a stopped and a killed campaign), shards merged, shared draws.
// Scenarios are the perturbed paper step of this folder cut to a few samples, so every test
// runs in seconds.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "campaign/runner.hpp"
#include "campaign/sampling.hpp"
#include "campaign_schema1.hpp"
#include "metrics/indexes.hpp"
#include "proc/exit_code.hpp"
#include "proc/process.hpp"

using namespace tsmpc;
using namespace tsmpc::campaign;
namespace fs = std::filesystem;

namespace {

std::string read(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void write(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::trunc);
  f << text;
}

// A temporary directory with the perturbed base scenario cut to `steps` samples.
struct Workdir {
  fs::path dir;
  explicit Workdir(int steps = 30) {
    char tmpl[] = "/tmp/tsmpc-campaign-test-XXXXXX";
    dir = mkdtemp(tmpl);
    std::string base = read(fs::path(TSMPC_SOURCE_DIR) / "tests/campaign/perturbed-step.yaml");
    base = std::regex_replace(base, std::regex("steps: 100"), "steps: " + std::to_string(steps));
    write(dir / "base.yaml", base);
  }
  ~Workdir() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  fs::path campaign(const std::string& name, const std::string& text) const {
    write(dir / name, text);
    return dir / name;
  }
};

const char* kSmall = R"(name: small
base: base.yaml
seed: 7
samples: 6
factors:
  plant.scale.Ixx: {range: [0.8, 1.2]}
  disturbances[0].sigma: {range: [0.5, 2.0]}
  sensors.noise_sigma: {values: [0.5, 1.0, 2.0]}
tunings:
  - {name: soft, lambda: 1.0}
  - {name: stiff, lambda: [10.0, 10.0, 20.0]}
)";

// A campaign on a base scenario of tests/models/ (models of other sizes than the quad-tilt-wing's).
std::string other_model_campaign(const std::string& base, const std::string& stiff_lambda) {
  return "name: other-model\nbase: " + (fs::path(TSMPC_SOURCE_DIR) / "tests/models" / base).string() +
         "\nseed: 3\nsamples: 4\nfactors:\n  plant.scale.k3: {range: [0.5, 1.5]}\n"
         "  sensors.noise_sigma[0]: {range: [0.001, 0.01]}\n"
         "tunings:\n  - {name: soft, lambda: 0.2, nc: 4, np: 20}\n  - {name: stiff, lambda: " +
         stiff_lambda + ", nc: 4, np: 20}\n";
}

bool same_double(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

// Every column but wall_us.
void expect_same_runs(const std::vector<RunRow>& a, const std::vector<RunRow>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const RunRow &x = a[i], &y = b[i];
    SCOPED_TRACE(x.run_key);
    EXPECT_EQ(x.run_key, y.run_key);
    EXPECT_EQ(x.tuning, y.tuning);
    EXPECT_EQ(x.sample, y.sample);
    EXPECT_EQ(x.seed, y.seed);
    EXPECT_EQ(x.factors, y.factors);
    EXPECT_EQ(x.status, y.status);
    EXPECT_EQ(x.diverged, y.diverged);
    EXPECT_EQ(x.outside, y.outside);
    EXPECT_EQ(x.saturated, y.saturated);
    EXPECT_EQ(x.not_settled, y.not_settled);
    EXPECT_EQ(x.failed, y.failed);
    EXPECT_EQ(x.outside_steps, y.outside_steps);
    EXPECT_EQ(x.longest_saturation, y.longest_saturation);
    EXPECT_EQ(x.steps, y.steps);
    ASSERT_EQ(x.outputs.size(), y.outputs.size());
    ASSERT_EQ(x.inputs.size(), y.inputs.size());
    for (std::size_t c = 0; c < x.outputs.size(); ++c) {
      const auto &p = x.outputs[c], &q = y.outputs[c];
      EXPECT_TRUE(same_double(p.rt, q.rt) && same_double(p.st, q.st) && same_double(p.ov, q.ov) &&
                  same_double(p.se, q.se))
          << "output " << c + 1;
    }
    for (std::size_t c = 0; c < x.inputs.size(); ++c) {
      const auto &p = x.inputs[c], &q = y.inputs[c];
      EXPECT_TRUE(same_double(p.varu, q.varu) && same_double(p.cse, q.cse) && same_double(p.cee, q.cee))
          << "input " << c + 1;
    }
    EXPECT_TRUE(same_double(x.max_abs_error, y.max_abs_error));
    EXPECT_EQ(x.error, y.error);
  }
}

void expect_same_trajectories(const CampaignReader& a, const CampaignReader& b, const std::vector<RunRow>& runs) {
  for (const auto& r : runs) {
    const auto ta = a.trajectory(r.run_key), tb = b.trajectory(r.run_key);
    ASSERT_EQ(ta.size(), tb.size()) << r.run_key;
    ASSERT_EQ(static_cast<std::int64_t>(ta.size()), r.steps) << r.run_key;
    for (std::size_t k = 0; k < ta.size(); ++k) {
      EXPECT_EQ(ta[k].step, tb[k].step);
      EXPECT_EQ(ta[k].y, tb[k].y);
      EXPECT_EQ(ta[k].y_meas, tb[k].y_meas);
      EXPECT_EQ(ta[k].u, tb[k].u);
      EXPECT_EQ(ta[k].d, tb[k].d);
      EXPECT_EQ(ta[k].y_des, tb[k].y_des);
    }
  }
}

RunOptions options(const fs::path& out, int jobs = 2) {
  RunOptions o;
  o.out = out;
  o.jobs = jobs;
  o.trajectories = true;
  return o;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

Factor range_factor(const std::string& name, double lo, double hi, int levels = 0) {
  Factor f;
  f.name = name;
  f.lo = lo;
  f.hi = hi;
  f.levels = levels;
  return f;
}

}  // namespace

// ---- sampling -------------------------------------------------------------------------------------

TEST(CampaignSampling, LatinHypercubeHasOneSamplePerStratumPerFactor) {
  const std::vector<Factor> f{range_factor("a", 0.0, 1.0), range_factor("b", -2.0, 6.0), range_factor("c", 10.0, 10.5)};
  for (std::int64_t n : {1, 7, 50}) {
    const auto s = latin_hypercube(f, n, 42);
    ASSERT_EQ(static_cast<std::int64_t>(s.size()), n);
    for (std::size_t j = 0; j < f.size(); ++j) {
      std::vector<int> count(n, 0);
      for (const auto& v : s) {
        const double u = (v[j] - f[j].lo) / (f[j].hi - f[j].lo);
        ASSERT_GE(u, 0.0);
        ASSERT_LT(u, 1.0);
        ++count[static_cast<int>(std::floor(u * double(n)))];
      }
      for (int c : count) EXPECT_EQ(c, 1) << "factor " << f[j].name << ", n " << n;
    }
  }
}

TEST(CampaignSampling, SameSeedSameSamplesOtherSeedOthers) {
  const std::vector<Factor> f{range_factor("a", 0.0, 1.0), range_factor("b", 0.0, 1.0)};
  EXPECT_EQ(latin_hypercube(f, 20, 3), latin_hypercube(f, 20, 3));
  EXPECT_NE(latin_hypercube(f, 20, 3), latin_hypercube(f, 20, 4));
  // The factors are permuted independently: the two columns are not in the same stratum order.
  const auto s = latin_hypercube(f, 20, 3);
  int same = 0;
  for (const auto& v : s) same += std::floor(v[0] * 20) == std::floor(v[1] * 20);
  EXPECT_LT(same, 20);
}

TEST(CampaignSampling, LevelsAndIntegersAreEquallyLikely) {
  Factor lv;
  lv.name = "levels";
  lv.values = {0.5, 1.0, 2.0};
  Factor in = range_factor("plant.actuator.delay_steps", 0, 3);
  in.target.integer = true;
  const auto s = latin_hypercube({lv, in}, 12, 9);
  std::map<double, int> a, b;
  for (const auto& v : s) {
    ++a[v[0]];
    ++b[v[1]];
  }
  EXPECT_EQ(a, (std::map<double, int>{{0.5, 4}, {1.0, 4}, {2.0, 4}}));
  EXPECT_EQ(b, (std::map<double, int>{{0, 3}, {1, 3}, {2, 3}, {3, 3}}));
}

TEST(CampaignSampling, UniformsAreUniform) {
  // 200 000 draws: the mean of U(0,1) within 5 sigma (sigma = 1/sqrt(12 n)), and the counts of
  // uniform_below(3) within 5 sigma of n/3 (sigma = sqrt(n p (1-p))).
  std::mt19937_64 g(5);
  const int n = 200000;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double u = uniform01(g);
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  EXPECT_NEAR(sum / n, 0.5, 5.0 / std::sqrt(12.0 * n));
  std::array<int, 3> c{};
  for (int i = 0; i < n; ++i) ++c[uniform_below(g, 3)];
  for (int k : c) EXPECT_NEAR(k, n / 3.0, 5.0 * std::sqrt(n * (1.0 / 3) * (2.0 / 3)));
  // The documented conversion: the top 53 bits of one output.
  std::mt19937_64 g1(11), g2(11);
  EXPECT_EQ(uniform01(g1), static_cast<double>(g2() >> 11) / 9007199254740992.0);
}

TEST(CampaignSampling, FullGridCoversEveryCombinationOnce) {
  Factor a = range_factor("a", 1.0, 2.0, 3);
  Factor b;
  b.name = "b";
  b.values = {10, 20};
  Factor c = range_factor("c", -1.0, 1.0, 2);
  const auto g = full_grid({a, b, c});
  ASSERT_EQ(g.size(), 12u);
  std::set<std::vector<double>> seen(g.begin(), g.end());
  EXPECT_EQ(seen.size(), 12u);
  for (double x : {1.0, 1.5, 2.0})
    for (double y : {10.0, 20.0})
      for (double z : {-1.0, 1.0}) EXPECT_TRUE(seen.count({x, y, z})) << x << " " << y << " " << z;
  // The first factor varies slowest, the last fastest.
  EXPECT_EQ(g[0], (std::vector<double>{1.0, 10.0, -1.0}));
  EXPECT_EQ(g[1], (std::vector<double>{1.0, 10.0, 1.0}));
  EXPECT_EQ(g[2], (std::vector<double>{1.0, 20.0, -1.0}));
  EXPECT_EQ(g[11], (std::vector<double>{2.0, 20.0, 1.0}));
  EXPECT_EQ(full_grid({}).size(), 1u);
}

// ---- the campaign file and factors -----------------------------------------------------------------

TEST(CampaignSpec, LoadsTheShippedDefaultCampaign) {
  const auto s = load_campaign(fs::path(TSMPC_SOURCE_DIR) / "tests/campaign/default-campaign.yaml");
  EXPECT_EQ(s.samples, 1000);
  EXPECT_EQ(s.factors.size(), 5u);
  EXPECT_EQ(s.tunings.size(), 1u);
  EXPECT_EQ(s.base.scenario.steps, 100);
  EXPECT_EQ(s.hash, sha256_hex(s.text));
  EXPECT_EQ(s.hash.size(), 64u);
}

TEST(CampaignSpec, Sha256OfKnownTexts) {
  // FIPS 180-2 test vectors.
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(CampaignSpec, FactorsSetOrScaleTheirField) {
  Workdir w;
  std::string text = std::string(R"(base: base.yaml
samples: 2
factors:
  plant.scale.Iyy: {range: [0.5, 1.5]}
  plant.actuator.delay_steps: {values: [0, 2]}
  plant.actuator.lag_s: {range: [0, 0.2]}
  disturbances[0].sigma: {range: [0.5, 2]}
  disturbances[0].sigma[2]: {range: [0, 0.01]}
  disturbances[0].tau_s: {range: [0.1, 1]}
  sensors.noise_sigma: {range: [0, 3]}
  sensors.bias[1]: {range: [-0.01, 0.01]}
  plant.parameters.Izz: {range: [0.05, 0.06]}
tunings: [{name: m, lambda: 1}]
)");
  const auto s = load_campaign(w.campaign("c.yaml", text));
  const auto& base = s.base.plant;
  const auto p = apply_factors(base, s.factors, {1.25, 2, 0.05, 3.0, 0.007, 0.3, 2.0, 0.004, 0.055}, 99);
  EXPECT_EQ(p.parameters.at("Izz"), 0.055) << "the plant's value of the model's parameter Izz";
  EXPECT_EQ(p.scale.at("Iyy"), 1.25);
  EXPECT_FALSE(p.parameters.count("Iyy")) << "a scale, not a value";
  EXPECT_EQ(p.scale.at("Ixx"), base.scale.at("Ixx"));  // not a factor: the base's 1.2
  EXPECT_EQ(p.actuator.delay_steps, 2);
  EXPECT_EQ(p.actuator.lag_s, 0.05);
  // sigma scaled by 3, then its component 2 set (factor order).
  EXPECT_DOUBLE_EQ(p.disturbances[0].sigma[0], 3.0 * base.disturbances[0].sigma[0]);
  EXPECT_DOUBLE_EQ(p.disturbances[0].sigma[1], 3.0 * base.disturbances[0].sigma[1]);
  EXPECT_EQ(p.disturbances[0].sigma[2], 0.007);
  EXPECT_EQ(p.disturbances[0].tau_s, 0.3);
  for (int j = 0; j < 6; ++j) EXPECT_DOUBLE_EQ(p.sensors.noise_sigma[j], 2.0 * base.sensors.noise_sigma[j]);
  EXPECT_EQ(p.sensors.bias[1], 0.004);
  EXPECT_EQ(p.sensors.bias[0], 0.0);
  // The run's seed reseeds the gust and the sensors, independently of the base's seeds.
  EXPECT_EQ(p.disturbances[0].seed, stream_seed(99, 0));
  EXPECT_EQ(p.sensors.seed, stream_seed(99, kSensorStream));
  EXPECT_NE(p.disturbances[0].seed, p.sensors.seed);
  EXPECT_NE(apply_factors(base, s.factors, {1.25, 2, 0.05, 3.0, 0.007, 0.3, 2.0, 0.004, 0.055}, 100).sensors.seed,
            p.sensors.seed);
  // A value the plant refuses names the factor's key.
  EXPECT_NE(error_of([&] { apply_factors(base, s.factors, {-1, 0, 0, 1, 0, 0.3, 1, 0, 0.055}, 1); }).find("plant.scale.Iyy"),
            std::string::npos);
}

TEST(CampaignSpec, BadInputNamesTheKey) {
  Workdir w;
  auto err = [&](const std::string& text) { return error_of([&] { load_campaign(w.campaign("bad.yaml", text)); }); };
  const std::string head = "base: base.yaml\nsamples: 4\n";
  const std::string tail = "tunings: [{name: m, lambda: 1}]\n";
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases{
      {head + "factors:\n  plant.scale.Ixy: {range: [1, 2]}\n" + tail,
       "factors.plant.scale.Ixy: unknown factor: model 'qtw' has no parameter Ixy (Ixx, Iyy, Izz, k, l, lambda_tr)"},
      {head + "factors:\n  plant.parameters.mass: {range: [1, 2]}\n" + tail,
       "factors.plant.parameters.mass: unknown factor: model 'qtw' has no parameter mass"},
      {head + "factors:\n  plant.scale.Ixx: {range: [1.3, 0.7]}\n" + tail, "factors.plant.scale.Ixx.range: lo > hi"},
      {head + "factors:\n  plant.scale.Ixx: {range: [0, 1]}\n" + tail, "factors.plant.scale.Ixx: value 0"},
      {head + "factors:\n  disturbances[3].sigma: {range: [1, 2]}\n" + tail, "factors.disturbances[3].sigma: the base scenario has 1"},
      {head + "factors:\n  disturbances[0].torque: {range: [1, 2]}\n" + tail, "is a gust, which has no 'torque'"},
      {head + "factors:\n  disturbances[0].sigma[3]: {range: [1, 2]}\n" + tail, "factors.disturbances[0].sigma[3]: component"},
      {head + "factors:\n  plant.actuator.delay_steps: {values: [0, 1.5]}\n" + tail, "delay_steps.values[1]: must be an integer"},
      {head + "factors:\n  sensors.noise_sigma: {range: [1, 2], values: [1]}\n" + tail, "needs exactly one of"},
      {"base: base.yaml\nsamples: 0\n" + tail, "samples: must be >= 1"},
      {"base: base.yaml\nsampling: grid\nsamples: 4\n" + tail, "samples: not used with sampling: grid"},
      {"base: base.yaml\nsampling: grid\nfactors:\n  plant.scale.Ixx: {range: [1, 2]}\n" + tail, "factors.plant.scale.Ixx.levels: missing"},
      {"base: base.yaml\nsampling: lhc\n" + tail, "sampling: must be lhs or grid"},
      {"samples: 4\n" + tail, "base: missing"},
      {"base: nope.yaml\n" + tail, "nope.yaml: cannot open"},
      {head + "tunings: []\n", "tunings: must be a non-empty list"},
      {head + "tunings: [{name: a, lambda: 1}, {name: a, lambda: 2}]\n", "tunings[1].name: 'a' appears twice"},
      {head + "tunings: [{name: a/b, lambda: 1}]\n", "tunings[0].name: must match"},
      {head + "tunings: [{name: a, method: grey-wolf}]\n", "tunings[0] (a).method: unknown method"},
      {head + "tunings: [{name: a, method: pso, population: 0}]\n", "tunings[0] (a)"},
      {head + tail + "failure: {saturation_samples: -1}\n", "failure.saturation_samples: must be >= 0"},
      {head + tail + "colour: blue\n", "colour: unknown key"},
  };
  for (const auto& c : cases) EXPECT_NE(err(c.text).find(c.expect), std::string::npos) << err(c.text) << "\n-- expected: " << c.expect;
  // Every message names the file.
  EXPECT_NE(err(cases[0].text).find("bad.yaml"), std::string::npos);
}

TEST(CampaignSpec, ShardsAreOneBased) {
  EXPECT_EQ(parse_shard("1/2").index, 1);
  EXPECT_EQ(parse_shard("2/2").index, 2);
  EXPECT_EQ(parse_shard("2/2").count, 2);
  for (const char* bad : {"0/2", "3/2", "1/0", "-1/2", "2", "a/b", "1/2x", ""}) {
    const std::string e = error_of([&] { parse_shard(bad); });
    EXPECT_NE(e.find("--shard"), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("1-based"), std::string::npos) << bad << ": " << e;
  }
}

// ---- runs -----------------------------------------------------------------------------------------

TEST(CampaignRun, RowsMatchAnIndependentEvaluationOfTheTrueOutputs) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", kSmall));
  const auto sum = run_campaign(spec, options(w.dir / "c.db"));
  EXPECT_TRUE(sum.complete);
  EXPECT_EQ(sum.total, 12);
  EXPECT_EQ(sum.done, 12);
  EXPECT_EQ(sum.steps, 12 * 30);
  const CampaignReader db(w.dir / "c.db");
  const auto runs = db.runs();
  ASSERT_EQ(runs.size(), 12u);
  const auto samples = campaign_samples(spec, 6);
  const auto info = db.info();
  EXPECT_EQ(info.meta.at("file_hash"), spec.hash);
  EXPECT_EQ(info.meta.at("samples"), "6");
  EXPECT_EQ(info.tunings_method.at("stiff"), "manual");
  for (const auto& r : runs) {
    SCOPED_TRACE(r.run_key);
    // Re-simulate the run from its stored factors and seed, by hand.
    control::SystemConfig cfg = spec.base;
    std::vector<double> v;
    for (const auto& f : spec.factors) v.push_back(r.factors.at(f.name));
    EXPECT_EQ(v, samples[r.sample]);
    EXPECT_EQ(r.seed, run_seed(7, r.sample));
    cfg.plant = apply_factors(spec.base.plant, spec.factors, v, r.seed);
    const auto tuning = parse_tuning_yaml(info.tunings_yaml.at(r.tuning), "db", *spec.base.model);
    const auto res = control::run_closed_loop(cfg, tuning);
    ASSERT_EQ(r.steps, 30);
    const double Ts = cfg.scenario.Ts;
    const int idx[3] = {0, 2, 4};
    std::int64_t outside = 0, longest = 0;
    std::array<int, 3> run{};
    for (const auto& s : res.steps) {
      outside += s.mem.outside();
      for (int i = 0; i < 3; ++i) {
        const double tol = 1e-6 * (cfg.bounds.u_max[i] - cfg.bounds.u_min[i]);
        const bool on = std::abs(s.blend.u[i] - cfg.bounds.u_max[i]) <= tol ||
                        std::abs(s.blend.u[i] - cfg.bounds.u_min[i]) <= tol;
        run[i] = on ? run[i] + 1 : 0;
        longest = std::max<std::int64_t>(longest, run[i]);
      }
    }
    EXPECT_EQ(r.outside_steps, outside);
    EXPECT_EQ(r.longest_saturation, longest);
    bool not_settled = false;
    double max_err = 0;
    for (int i = 0; i < 3; ++i) {
      std::vector<double> y, ym, u;
      for (const auto& s : res.steps) {
        y.push_back(s.x_true[idx[i]]);
        ym.push_back(s.x[idx[i]]);
        u.push_back(s.blend.u[i]);
      }
      y.push_back(res.final_state[idx[i]]);
      const double ref = cfg.scenario.references[0].y_des[i];
      const auto st = metrics::step_indexes(y, Ts, 0.0, ref);
      const auto ci = metrics::control_indexes(u, Ts, 0.0);
      EXPECT_TRUE(same_double(r.outputs[i].rt, st.rise_time));
      EXPECT_TRUE(same_double(r.outputs[i].st, st.settling_time));
      EXPECT_EQ(r.outputs[i].ov, st.overshoot_pct);
      EXPECT_EQ(r.outputs[i].se, st.static_error);
      EXPECT_EQ(r.outputs[i].se, std::abs(ref - y.back()));
      EXPECT_EQ(r.inputs[i].cse, ci.cse);
      EXPECT_EQ(r.inputs[i].cee, ci.cee);
      EXPECT_EQ(r.inputs[i].varu, ci.varu);
      not_settled = not_settled || !st.settled;
      // The indexes are on the true outputs: the measured ones differ (noise).
      EXPECT_NE(ym, std::vector<double>(y.begin(), y.end() - 1));
      // max_abs_error: from k = 0 + 5 s / 0.1 s = 50 > N = 30, so only y(N).
      max_err = std::max(max_err, std::abs(ref - y.back()));
    }
    EXPECT_EQ(r.not_settled, not_settled);
    EXPECT_EQ(r.max_abs_error, max_err);
    EXPECT_EQ(r.failed, r.diverged || r.outside || r.saturated || r.not_settled);
    EXPECT_FALSE(r.diverged);
    EXPECT_EQ(r.status, "ok");
    // Trajectory: the true and measured outputs, the command and the disturbance.
    const auto t = db.trajectory(r.run_key);
    ASSERT_EQ(t.size(), 30u);
    for (int k = 0; k < 30; ++k)
      for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(t[k].y[i], res.steps[k].x_true[idx[i]]);
        EXPECT_EQ(t[k].y_meas[i], res.steps[k].x[idx[i]]);
        EXPECT_EQ(t[k].u[i], res.steps[k].blend.u[i]);
        EXPECT_EQ(t[k].d[i], res.steps[k].disturbance[i]);
      }
  }
  // In 30 samples (3 s) the paper step does not settle with lambda 10 on every channel: the
  // flag is exercised (and is recomputed above).
  bool any_not_settled = false;
  for (const auto& r : runs) any_not_settled = any_not_settled || r.not_settled;
  EXPECT_TRUE(any_not_settled);
}

TEST(CampaignRun, FailureLimitsFlagDivergenceAndSaturation) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", std::string(kSmall) +
                                                           "failure: {divergence_rad: 0.3, saturation_samples: 0}\n"));
  run_campaign(spec, options(w.dir / "c.db"));
  const auto runs = CampaignReader(w.dir / "c.db").runs();
  for (const auto& r : runs) {
    // Every run starts 0.6 rad from phi's reference: beyond 0.3 rad.
    EXPECT_TRUE(r.diverged) << r.run_key;
    EXPECT_EQ(r.status, "diverged");
    EXPECT_NE(r.error.find("failure.divergence_rad"), std::string::npos);
    EXPECT_EQ(r.saturated, r.longest_saturation > 0);
    EXPECT_TRUE(r.failed);
  }
  bool any_saturated = false;
  for (const auto& r : runs) any_saturated = any_saturated || r.saturated;
  EXPECT_TRUE(any_saturated);
}

TEST(CampaignRun, TuningsShareTheDrawsOfASample) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", kSmall));
  run_campaign(spec, options(w.dir / "c.db"));
  const CampaignReader db(w.dir / "c.db");
  std::map<std::int64_t, std::vector<RunRow>> by_sample;
  for (const auto& r : db.runs()) by_sample[r.sample].push_back(r);
  std::set<std::uint64_t> seeds;
  for (const auto& [s, rows] : by_sample) {
    ASSERT_EQ(rows.size(), 2u);
    EXPECT_EQ(rows[0].seed, rows[1].seed);
    EXPECT_EQ(rows[0].factors, rows[1].factors);
    seeds.insert(rows[0].seed);
    const auto a = db.trajectory(rows[0].run_key), b = db.trajectory(rows[1].run_key);
    ASSERT_EQ(a.size(), b.size());
    bool control_differs = false;
    for (std::size_t k = 0; k < a.size(); ++k) {
      // The gust does not depend on the control: the same torque sequence for both tunings.
      EXPECT_EQ(a[k].d, b[k].d) << "sample " << s << " k " << k;
      // Nor does the sensor noise: y_meas - y is the same n(k) (up to the rounding of the sum).
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(a[k].y_meas[i] - a[k].y[i], b[k].y_meas[i] - b[k].y[i], 1e-15) << "sample " << s << " k " << k;
      control_differs = control_differs || a[k].u != b[k].u;
    }
    EXPECT_TRUE(control_differs);
    // Some noise really is drawn.
    EXPECT_NE(a[5].y_meas[0], a[5].y[0]);
  }
  EXPECT_EQ(seeds.size(), by_sample.size());  // and every sample has its own draws
}

TEST(CampaignRun, StoppedCampaignResumesToTheUninterruptedDatabase) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", kSmall));
  run_campaign(spec, options(w.dir / "full.db"));
  auto part = options(w.dir / "part.db", 2);
  part.max_runs = 5;
  const auto first = run_campaign(spec, part);
  EXPECT_EQ(first.done, 5);
  EXPECT_FALSE(first.complete);
  EXPECT_EQ(CampaignReader(w.dir / "part.db").runs().size(), 5u);
  const auto second = run_campaign(spec, options(w.dir / "part.db", 1));
  EXPECT_EQ(second.skipped, 5);
  EXPECT_EQ(second.done, 7);
  EXPECT_TRUE(second.complete);
  const CampaignReader a(w.dir / "full.db"), b(w.dir / "part.db");
  expect_same_runs(a.runs(), b.runs());
  expect_same_trajectories(a, b, a.runs());
  // Nothing left to do: a third call runs nothing.
  EXPECT_EQ(run_campaign(spec, options(w.dir / "part.db")).done, 0);
}

// Starts the CLI on the campaign, reads its progress lines until 3 runs are committed, sends
// `sig`, and returns how it ended; then resumes it to the end and checks the database equals an
// uninterrupted one.
static void interrupt_and_resume(int sig) {
  Workdir w(100);
  const std::string text = std::regex_replace(std::string(kSmall), std::regex("samples: 6"), "samples: 40");
  const auto file = w.campaign("c.yaml", text);
  run_campaign(load_campaign(file), options(w.dir / "full.db"));

  proc::Options o;
  o.argv = {TSMPC_CAMPAIGN_EXE, "run", file.string(), "--out", (w.dir / "killed.db").string(), "--jobs", "1",
            "--trajectories", "--progress-interval", "0"};
  o.err = proc::Stream::pipe();
  o.out = proc::Stream::null();
  auto child = proc::Child::spawn(o);
  // Read progress lines until 3 runs are committed, then SIGKILL (no clean-up can run).
  std::string buf;
  char c;
  const std::regex done_re(R"(tsmpc-campaign: (\d+)/80 runs)");
  int done = 0;
  while (done < 3 && ::read(child.stderr_pipe().get(), &c, 1) == 1) {
    if (c != '\n') {
      buf += c;
      continue;
    }
    std::smatch m;
    if (std::regex_search(buf, m, done_re)) done = std::stoi(m[1]);
    buf.clear();
  }
  ASSERT_GE(done, 3);
  child.signal(sig);
  const auto ex = child.wait();
  ASSERT_TRUE(ex);
  if (sig == SIGKILL) {
    ASSERT_TRUE(ex->signaled) << "the campaign ended before it was killed";
  } else {
    // SIGINT: the runs under way are finished and written, the exit code says "stopped".
    ASSERT_EQ(ex->code(), 130) << "the campaign ended before it was stopped";
  }
  const auto kept = CampaignReader(w.dir / "killed.db").runs();
  EXPECT_GE(kept.size(), 3u);
  EXPECT_LT(kept.size(), 80u);

  o.err = proc::Stream::null();
  o.argv.resize(o.argv.size() - 2);
  auto again = proc::Child::spawn(o);
  const auto ex2 = again.wait();
  ASSERT_TRUE(ex2 && ex2->success());
  const CampaignReader a(w.dir / "full.db"), b(w.dir / "killed.db");
  expect_same_runs(a.runs(), b.runs());
  expect_same_trajectories(a, b, a.runs());
}

TEST(CampaignRun, KilledProcessResumesToTheUninterruptedDatabase) { interrupt_and_resume(SIGKILL); }

TEST(CampaignRun, InterruptedProcessStopsCleanlyAndResumes) { interrupt_and_resume(SIGINT); }

TEST(CampaignRun, ADifferentCampaignFileIsRefusedOnResume) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", kSmall));
  auto o = options(w.dir / "c.db");
  o.max_runs = 2;
  run_campaign(spec, o);
  const auto other = load_campaign(w.campaign("c.yaml", std::string(kSmall) + "# changed\n"));
  const std::string e = error_of([&] { run_campaign(other, options(w.dir / "c.db")); });
  EXPECT_NE(e.find("campaign.file_hash differs"), std::string::npos) << e;
  EXPECT_NE(e.find("c.db"), std::string::npos) << e;
  auto more = options(w.dir / "c.db");
  more.samples = 9;
  const std::string e2 = error_of([&] { run_campaign(spec, more); });
  EXPECT_NE(e2.find("campaign.samples differs"), std::string::npos) << e2;
  EXPECT_EQ(CampaignReader(w.dir / "c.db").runs().size(), 2u);  // nothing lost
}

TEST(CampaignRun, TuningsAreResolvedOnceAndStored) {
  Workdir w;
  control::TuningSet t;
  t.regions.resize(4);
  for (int j = 0; j < 4; ++j) t.regions[j] = {j + 1, 4, 20, Eigen::VectorXd::Constant(12, 3.0)};
  t.method = "manual";
  control::write_tuning_file((w.dir / "t.yaml").string(), t);
  const std::string text = std::string(kSmall) + "  - {name: filed, file: t.yaml}\n";
  const auto spec = load_campaign(w.campaign("c.yaml", text));
  auto o = options(w.dir / "c.db");
  o.max_runs = 3;
  run_campaign(spec, o);
  // The file changes: the resumed campaign still runs the tuning it stored.
  for (auto& r : t.regions) r.lambda.setConstant(300.0);
  control::write_tuning_file((w.dir / "t.yaml").string(), t);
  run_campaign(spec, options(w.dir / "c.db"));
  const auto info = CampaignReader(w.dir / "c.db").info();
  const auto stored = parse_tuning_yaml(info.tunings_yaml.at("filed"), "db", *spec.base.model);
  EXPECT_EQ(stored.regions[2].lambda, Eigen::VectorXd::Constant(12, 3.0));
  EXPECT_EQ(stored.regions[2].nc, 4);
  EXPECT_EQ(info.tunings_method.at("filed"), "file");
  const auto soft = parse_tuning_yaml(info.tunings_yaml.at("soft"), "db", *spec.base.model);
  EXPECT_EQ(soft.regions[0].nc, 5);
  EXPECT_EQ(soft.regions[0].np, 29);
  EXPECT_EQ(soft.regions[0].lambda, Eigen::VectorXd::Constant(15, 1.0));
  const auto stiff = parse_tuning_yaml(info.tunings_yaml.at("stiff"), "db", *spec.base.model);
  EXPECT_EQ(stiff.regions[3].lambda[2], 20.0);
  EXPECT_EQ(stiff.regions[3].lambda[14], 20.0);
  EXPECT_EQ(stiff.regions[3].lambda[13], 10.0);
  // And the runs of the file tuning equal a fresh campaign with the original file.
  for (auto& r : t.regions) r.lambda.setConstant(3.0);
  control::write_tuning_file((w.dir / "t.yaml").string(), t);
  run_campaign(spec, options(w.dir / "fresh.db"));
  expect_same_runs(CampaignReader(w.dir / "fresh.db").runs(), CampaignReader(w.dir / "c.db").runs());
}

TEST(CampaignRun, PsoAndAnalyticalTuningsAreTheTunersOnTheBase) {
  Workdir w(20);
  const auto spec = load_campaign(w.campaign("c.yaml", R"(base: base.yaml
samples: 1
tunings:
  - {name: analytical, method: analytical}
  - {name: pso, method: pso, seed: 3, population: 4, iterations: 2}
)"));
  run_campaign(spec, options(w.dir / "c.db"));
  const auto info = CampaignReader(w.dir / "c.db").info();
  tuning::PsoSettings ps;
  ps.seed = 3;
  ps.population = 4;
  ps.iterations = 2;
  const auto pso = tuning::run_pso(spec.base, ps).tuning;
  const auto an = tuning::tune_analytical(spec.base).tuning;
  const auto sp = parse_tuning_yaml(info.tunings_yaml.at("pso"), "db", *spec.base.model);
  const auto sa = parse_tuning_yaml(info.tunings_yaml.at("analytical"), "db", *spec.base.model);
  for (int j = 0; j < 4; ++j) {
    EXPECT_EQ(sp.regions[j].lambda, pso.regions[j].lambda);  // 17 digits round-trip exactly
    EXPECT_EQ(sa.regions[j].lambda, an.regions[j].lambda);
    EXPECT_EQ(sa.regions[j].np, an.regions[j].np);
    EXPECT_EQ(sa.regions[j].nc, an.regions[j].nc);
  }
  EXPECT_EQ(info.tunings_method.at("pso"), "pso");
  EXPECT_EQ(CampaignReader(w.dir / "c.db").runs().size(), 2u);
}

// ---- shards and merge -----------------------------------------------------------------------------

TEST(CampaignMerge, TwoShardsMergedEqualTheUnshardedCampaign) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", std::regex_replace(std::string(kSmall), std::regex("samples: 6"), "samples: 7")));
  run_campaign(spec, options(w.dir / "full.db"));
  auto s1 = options(w.dir / "s1.db", 1);
  s1.shard = {1, 2};
  auto s2 = options(w.dir / "s2.db", 2);
  s2.shard = {2, 2};
  EXPECT_EQ(run_campaign(spec, s1).total, 8);  // samples 0, 2, 4, 6 x 2 tunings
  EXPECT_EQ(run_campaign(spec, s2).total, 6);  // samples 1, 3, 5
  for (const auto& r : CampaignReader(w.dir / "s2.db").runs()) EXPECT_EQ(r.sample % 2, 1);
  const auto m = merge({w.dir / "s1.db", w.dir / "s2.db"}, w.dir / "merged.db");
  EXPECT_EQ(m.runs_added, 14);
  EXPECT_EQ(m.trajectory_rows, 14 * 30);
  const CampaignReader a(w.dir / "full.db"), b(w.dir / "merged.db");
  expect_same_runs(a.runs(), b.runs());
  expect_same_trajectories(a, b, a.runs());
  EXPECT_EQ(a.info().tunings_yaml, b.info().tunings_yaml);
  EXPECT_EQ(b.info().meta.at("file_hash"), spec.hash);
  EXPECT_EQ(b.info().meta.at("shard"), "merged");
  // Merging a shard again adds nothing and is not an error (same values).
  const auto again = merge({w.dir / "s1.db"}, w.dir / "merged.db");
  EXPECT_EQ(again.runs_added, 0);
  EXPECT_EQ(again.runs_same, 8);
}

TEST(CampaignMerge, RefusesOtherCampaignsAndConflictingRuns) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", kSmall));
  auto o = options(w.dir / "a.db");
  o.shard = {1, 2};
  run_campaign(spec, o);
  const auto other = load_campaign(w.campaign("d.yaml", std::string(kSmall) + "# another campaign\n"));
  auto p = options(w.dir / "b.db");
  p.shard = {2, 2};
  run_campaign(other, p);
  const std::string e = error_of([&] { merge({w.dir / "a.db", w.dir / "b.db"}, w.dir / "m.db"); });
  EXPECT_NE(e.find("campaign.file_hash differs"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(w.dir / "m.db"));

  // The same run with a different value: an error, and the output is left as it was.
  fs::copy_file(w.dir / "a.db", w.dir / "a2.db");
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((w.dir / "a2.db").c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, "UPDATE runs SET rt1 = rt1 + 1e-9 WHERE run_key = 'soft/2'", nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  merge({w.dir / "a.db"}, w.dir / "m.db");
  const std::string e2 = error_of([&] { merge({w.dir / "a2.db"}, w.dir / "m.db"); });
  EXPECT_NE(e2.find("run soft/2"), std::string::npos) << e2;
  EXPECT_NE(e2.find("different values"), std::string::npos) << e2;
  expect_same_runs(CampaignReader(w.dir / "m.db").runs(), CampaignReader(w.dir / "a.db").runs());
  // wall_us alone may differ (the same run timed twice): not a conflict.
  fs::copy_file(w.dir / "a.db", w.dir / "a3.db");
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((w.dir / "a3.db").c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, "UPDATE runs SET wall_us = wall_us + 1", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  const auto m3 = merge({w.dir / "a3.db"}, w.dir / "m.db");
  EXPECT_EQ(m3.runs_added, 0);
  EXPECT_EQ(m3.runs_same, 6);
}

// ---- the command line ------------------------------------------------------------------------------

TEST(CampaignCli, BadInputExitsNonZeroNamingTheInput) {
  Workdir w;
  const auto file = w.campaign("c.yaml", kSmall);
  auto run = [&](std::vector<std::string> args) {
    proc::Options o;
    o.argv = {TSMPC_CAMPAIGN_EXE};
    o.argv.insert(o.argv.end(), args.begin(), args.end());
    o.err = proc::Stream::file(w.dir / "err.txt");
    o.out = proc::Stream::null();
    auto c = proc::Child::spawn(o);
    const auto ex = c.wait();
    return std::make_pair(ex ? ex->code() : -1, read(w.dir / "err.txt"));
  };
  const std::string db = (w.dir / "x.db").string();
  for (const auto& [args, expect] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"run", file.string(), "--out", db, "--shard", "3/2"}, "--shard 3/2: i out of range (shards are 1-based"},
           {{"run", file.string(), "--out", db, "--shard", "0/2"}, "--shard 0/2"},
           {{"run", file.string(), "--out", db, "--samples", "0"}, "--samples: must be >= 1"},
           {{"run", (w.dir / "missing.yaml").string(), "--out", db}, "missing.yaml: cannot open campaign file"},
       }) {
    const auto [code, err] = run(args);
    EXPECT_NE(code, 0) << err;
    EXPECT_NE(err.find(expect), std::string::npos) << err;
  }
  EXPECT_FALSE(fs::exists(db));
  // A good run, then merge through the CLI.
  EXPECT_EQ(run({"run", file.string(), "--out", db, "--shard", "1/2", "-q"}).first, 0);
  EXPECT_EQ(run({"merge", (w.dir / "m.db").string(), db}).first, 0);
  EXPECT_EQ(CampaignReader(w.dir / "m.db").runs().size(), 6u);
  // --tunings-only: a database with the resolved tunings and no run, to copy to every shard.
  const std::string t = (w.dir / "t.db").string();
  EXPECT_EQ(run({"run", file.string(), "--out", t, "--tunings-only", "-q"}).first, 0);
  EXPECT_EQ(CampaignReader(t).runs().size(), 0u);
  EXPECT_EQ(CampaignReader(t).info().tunings_yaml.size(), 2u);
  // Merging into a database of another campaign is refused, naming the key.
  const auto other = w.campaign("o.yaml", std::string(kSmall) + "# other\n");
  EXPECT_EQ(run({"run", other.string(), "--out", (w.dir / "o.db").string(), "-q"}).first, 0);
  const auto [code, err] = run({"merge", (w.dir / "m.db").string(), (w.dir / "o.db").string()});
  EXPECT_NE(code, 0);
  EXPECT_NE(err.find("campaign.file_hash differs"), std::string::npos) << err;
  // Resuming into a database of another campaign or of another model is bad input, naming both.
  const auto [code2, err2] = run({"run", other.string(), "--out", db, "-q"});
  EXPECT_EQ(code2, to_int(ExitCode::bad_input)) << err2;
  EXPECT_NE(err2.find("campaign.file_hash differs"), std::string::npos) << err2;
  const auto pair = w.campaign("p.yaml", other_model_campaign("duffing-pair-step.yaml", "[1.0, 2.0]"));
  const auto [code3, err3] = run({"run", pair.string(), "--out", db, "-q"});
  EXPECT_EQ(code3, to_int(ExitCode::bad_input)) << err3;
  EXPECT_NE(err3.find(db + ": model 'qtw'"), std::string::npos) << err3;
  EXPECT_NE(err3.find("model 'duffing-pair'"), std::string::npos) << err3;
  EXPECT_EQ(CampaignReader(db).runs().size(), 6u);
}

// ---- other models and schema 1 ---------------------------------------------------------------------

namespace {

sqlite3* open_db(const fs::path& file) {
  sqlite3* db = nullptr;
  if (sqlite3_open(file.c_str(), &db) != SQLITE_OK) throw std::runtime_error("cannot open " + file.string());
  return db;
}

// The rows of a one-column query.
std::vector<std::string> strings(const fs::path& file, const std::string& sql, int column = 0) {
  sqlite3* db = open_db(file);
  sqlite3_stmt* s = nullptr;
  std::vector<std::string> out;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) == SQLITE_OK)
    while (sqlite3_step(s) == SQLITE_ROW) out.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(s, column)));
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

std::vector<std::string> columns_of(const fs::path& file, const std::string& table) {
  return strings(file, "PRAGMA table_info(" + table + ")", 1);
}

// A copy of a quad-tilt-wing campaign database in schema 1 (campaign_schema1.hpp): only the
// first `keep` runs (by run_key) and their trajectories.
void write_schema1_copy(const fs::path& from, const fs::path& to, int keep) {
  const std::string names = test::schema1_run_columns();
  sqlite3* db = open_db(to);
  test::sqlite_exec(db, test::schema1_sql());
  test::sqlite_exec(db, "ATTACH '" + from.string() + "' AS src;"
                    "INSERT INTO campaign SELECT key, value FROM src.campaign WHERE key NOT IN "
                    "('model', 'ny', 'nu', 'outputs', 'inputs', 'model_sha256', 'model_text');"
                    "UPDATE campaign SET value = '1' WHERE key = 'schema_version';"
                    "INSERT INTO tunings SELECT name, method, tuning_yaml FROM src.tunings;"
                    "INSERT INTO runs(" + names + ") SELECT " + names + " FROM src.runs ORDER BY run_key LIMIT " +
                    std::to_string(keep) + ";"
                    "INSERT INTO trajectories SELECT * FROM src.trajectories WHERE run_key IN (SELECT run_key FROM runs);"
                    "DETACH src;");
  sqlite3_close(db);
}

}  // namespace

TEST(CampaignOtherModels, RowsAreSizedByTheModelAndMatchAnIndependentEvaluation) {
  struct Case {
    const char* base;
    const char* stiff_lambda;
    int ny, nu;
    std::vector<std::string> outputs;
  };
  for (const Case& c : {Case{"duffing2-step.yaml", "[1.0]", 1, 1, {"position"}},
                        Case{"duffing-pair-step.yaml", "[1.0, 2.0]", 2, 2, {"position1", "position2"}}}) {
    SCOPED_TRACE(c.base);
    Workdir w;
    const auto spec = load_campaign(w.campaign("c.yaml", other_model_campaign(c.base, c.stiff_lambda)));
    const model::Model& m = *spec.base.model;
    ASSERT_EQ(m.ny(), c.ny);
    ASSERT_EQ(m.nu(), c.nu);
    const auto sum = run_campaign(spec, options(w.dir / "c.db"));
    ASSERT_TRUE(sum.complete);
    ASSERT_EQ(sum.done, 8);
    const fs::path file = w.dir / "c.db";
    const CampaignReader db(file);
    // The model's sizes, names and units are recorded, and size the columns.
    EXPECT_EQ(db.model(), campaign_model(m));
    std::vector<std::string> names;
    for (const auto& o : db.model().outputs) names.push_back(o.name);
    EXPECT_EQ(names, c.outputs);
    EXPECT_EQ(db.model().inputs.at(0).unit, "N");
    const auto info = db.info();
    EXPECT_EQ(info.meta.at("model"), m.name());
    EXPECT_EQ(info.meta.at("ny"), std::to_string(c.ny));
    EXPECT_EQ(info.meta.at("nu"), std::to_string(c.nu));
    EXPECT_EQ(info.meta.at("model_sha256"), m.sha256());
    EXPECT_EQ(info.meta.at("schema_version"), std::to_string(kCampaignSchemaVersion));
    std::vector<std::string> runs_cols{"run_key", "tuning", "sample", "seed", "factors_json", "status", "diverged",
                                       "outside", "saturated", "not_settled", "failed", "outside_steps",
                                       "longest_saturation", "steps"};
    std::vector<std::string> traj_cols{"run_key", "step", "t"};
    for (int i = 1; i <= c.ny; ++i)
      for (const char* n : {"rt", "st", "ov", "se"}) runs_cols.push_back(n + std::to_string(i));
    for (int j = 1; j <= c.nu; ++j)
      for (const char* n : {"varu", "cse", "cee"}) runs_cols.push_back(n + std::to_string(j));
    for (const char* n : {"max_abs_error", "wall_us", "error"}) runs_cols.push_back(n);
    for (const char* g : {"y", "ym", "ydes"})
      for (int i = 1; i <= c.ny; ++i) traj_cols.push_back(g + std::to_string(i));
    for (const char* g : {"u", "d"})
      for (int j = 1; j <= c.nu; ++j) traj_cols.push_back(g + std::to_string(j));
    EXPECT_EQ(columns_of(file, "runs"), runs_cols);
    EXPECT_EQ(columns_of(file, "trajectories"), traj_cols);

    bool noise_seen = false;
    for (const auto& r : db.runs()) {
      SCOPED_TRACE(r.run_key);
      ASSERT_EQ(r.outputs.size(), static_cast<std::size_t>(c.ny));
      ASSERT_EQ(r.inputs.size(), static_cast<std::size_t>(c.nu));
      // Re-simulate the run from its stored factors and seed; outputs through the model's own
      // output expressions (not C).
      control::SystemConfig cfg = spec.base;
      std::vector<double> v;
      for (const auto& f : spec.factors) v.push_back(r.factors.at(f.name));
      cfg.plant = apply_factors(spec.base.plant, spec.factors, v, r.seed);
      const auto res = control::run_closed_loop(cfg, parse_tuning_yaml(info.tunings_yaml.at(r.tuning), "db", m));
      const int N = static_cast<int>(res.steps.size());
      ASSERT_EQ(r.steps, N);
      auto outputs_at = [&](const Eigen::VectorXd& x) {
        Eigen::VectorXd y(c.ny);
        m.output_values(x, y);
        return y;
      };
      const double Ts = cfg.scenario.Ts;
      const Eigen::VectorXd ref = cfg.scenario.references.at(0).y_des;
      const int from = std::min(N, static_cast<int>(std::lround(5.0 / Ts)));  // settle window 5 s after k0 = 0
      bool not_settled = false;
      double max_err = 0;
      for (int i = 0; i < c.ny; ++i) {
        std::vector<double> y;
        for (const auto& s : res.steps) y.push_back(outputs_at(s.x_true)[i]);
        y.push_back(outputs_at(res.final_state)[i]);
        const auto st = metrics::step_indexes(y, Ts, y[0], ref[i]);
        EXPECT_TRUE(same_double(r.outputs[i].rt, st.rise_time)) << "output " << i;
        EXPECT_TRUE(same_double(r.outputs[i].st, st.settling_time)) << "output " << i;
        EXPECT_EQ(r.outputs[i].ov, st.overshoot_pct) << "output " << i;
        EXPECT_EQ(r.outputs[i].se, std::abs(ref[i] - y.back())) << "output " << i;
        not_settled = not_settled || !st.settled;
        for (int k = from; k <= N; ++k) max_err = std::max(max_err, std::abs(y[k] - ref[i]));
      }
      for (int j = 0; j < c.nu; ++j) {
        std::vector<double> u;
        for (const auto& s : res.steps) u.push_back(s.blend.u[j]);
        const auto ci = metrics::control_indexes(u, Ts, cfg.scenario.u_prev0[j]);
        EXPECT_EQ(r.inputs[j].varu, ci.varu) << "input " << j;
        EXPECT_EQ(r.inputs[j].cse, ci.cse) << "input " << j;
        EXPECT_EQ(r.inputs[j].cee, ci.cee) << "input " << j;
      }
      EXPECT_EQ(r.not_settled, not_settled);
      EXPECT_EQ(r.max_abs_error, max_err);
      EXPECT_EQ(r.status, "ok");
      // The stored trajectory is the re-simulated one, sized by the model.
      const auto t = db.trajectory(r.run_key);
      ASSERT_EQ(static_cast<int>(t.size()), N);
      for (int k = 0; k < N; ++k) {
        ASSERT_EQ(t[k].y.size(), static_cast<std::size_t>(c.ny));
        ASSERT_EQ(t[k].u.size(), static_cast<std::size_t>(c.nu));
        for (int i = 0; i < c.ny; ++i) {
          EXPECT_EQ(t[k].y[i], outputs_at(res.steps[k].x_true)[i]);
          EXPECT_EQ(t[k].y_meas[i], outputs_at(res.steps[k].x)[i]);
          EXPECT_EQ(t[k].y_des[i], ref[i]);
        }
        for (int j = 0; j < c.nu; ++j) {
          EXPECT_EQ(t[k].u[j], res.steps[k].blend.u[j]);
          EXPECT_EQ(t[k].d[j], res.steps[k].disturbance[j]);
        }
        noise_seen = noise_seen || t[k].y_meas[0] != t[k].y[0];
      }
    }
    EXPECT_TRUE(noise_seen);  // sensors.noise_sigma[0] drew noise on the first output
  }
}

TEST(CampaignOtherModels, ALambdaListHasOneEntryPerInputOfTheModel) {
  Workdir w;
  const std::string e =
      error_of([&] { load_campaign(w.campaign("c.yaml", other_model_campaign("duffing-pair-step.yaml", "[1.0, 2.0, 3.0]"))); });
  EXPECT_NE(e.find("tunings[1] (stiff).lambda: must be a number or 2 numbers (one per input of the model), got 3"),
            std::string::npos)
      << e;
}

TEST(CampaignOtherModels, ResumeAndMergeRefuseAnotherModelNamingBoth) {
  Workdir w;
  const auto qtw = load_campaign(w.campaign("q.yaml", kSmall));
  const auto pair = load_campaign(w.campaign("p.yaml", other_model_campaign("duffing-pair-step.yaml", "[1.0, 2.0]")));
  auto o = options(w.dir / "q.db");
  o.max_runs = 2;
  run_campaign(qtw, o);
  o.out = w.dir / "p.db";
  run_campaign(pair, o);
  auto names_both = [](const std::string& e) {
    return e.find("model 'qtw' (3 outputs: phi, theta, psi; 3 inputs: tau_phi, tau_theta, tau_psi)") != std::string::npos &&
           e.find("model 'duffing-pair' (2 outputs: position1, position2; 2 inputs: f1, f2)") != std::string::npos;
  };
  // Resume into a database of another model.
  const std::string e = error_of([&] { run_campaign(pair, options(w.dir / "q.db")); });
  EXPECT_TRUE(names_both(e)) << e;
  EXPECT_NE(e.find((w.dir / "q.db").string()), std::string::npos) << e;
  EXPECT_EQ(CampaignReader(w.dir / "q.db").runs().size(), 2u);
  // Merge of shards of two models, and into an output of another model.
  const std::string e2 = error_of([&] { merge({w.dir / "q.db", w.dir / "p.db"}, w.dir / "m.db"); });
  EXPECT_TRUE(names_both(e2)) << e2;
  EXPECT_NE(e2.find((w.dir / "q.db").string()), std::string::npos) << e2;
  EXPECT_NE(e2.find((w.dir / "p.db").string()), std::string::npos) << e2;
  EXPECT_FALSE(fs::exists(w.dir / "m.db"));
  merge({w.dir / "q.db"}, w.dir / "m.db");
  const std::string e3 = error_of([&] { merge({w.dir / "p.db"}, w.dir / "m.db"); });
  EXPECT_TRUE(names_both(e3)) << e3;
  EXPECT_NE(e3.find((w.dir / "m.db").string()), std::string::npos) << e3;
  EXPECT_EQ(CampaignReader(w.dir / "m.db").runs().size(), 2u);
}

TEST(CampaignSchema1, ADatabaseOfSchemaOneIsReadResumedAndMerged) {
  Workdir w;
  const auto spec = load_campaign(w.campaign("c.yaml", kSmall));
  run_campaign(spec, options(w.dir / "full.db"));
  write_schema1_copy(w.dir / "full.db", w.dir / "old.db", 5);
  const CampaignReader full(w.dir / "full.db");
  const auto all = full.runs();
  {
    const CampaignReader old(w.dir / "old.db");
    // Schema 1 is read as the quad-tilt-wing's, which is what the model file says.
    EXPECT_EQ(old.model(), schema1_model());
    EXPECT_EQ(schema1_model(), campaign_model(*spec.base.model));
    const auto runs = old.runs();
    ASSERT_EQ(runs.size(), 5u);
    std::vector<RunRow> first;
    for (const auto& r : all)
      if (r.tuning == "soft" && r.sample < 5) first.push_back(r);
    expect_same_runs(runs, first);
    expect_same_trajectories(old, full, runs);
  }
  // Resumed in place: the missing runs are added to the schema-1 tables, which stay schema 1.
  const auto sum = run_campaign(spec, options(w.dir / "old.db"));
  EXPECT_EQ(sum.skipped, 5);
  EXPECT_EQ(sum.done, 7);
  EXPECT_EQ(strings(w.dir / "old.db", "PRAGMA user_version"), std::vector<std::string>{"1"});
  const CampaignReader resumed(w.dir / "old.db");
  expect_same_runs(resumed.runs(), all);
  expect_same_trajectories(resumed, full, all);
  // Merged with a shard of schema 2 of the same campaign: a schema-2 output of the model.
  auto s2 = options(w.dir / "s2.db");
  s2.shard = {2, 2};
  run_campaign(spec, s2);
  merge({w.dir / "old.db", w.dir / "s2.db"}, w.dir / "merged.db");
  const CampaignReader merged(w.dir / "merged.db");
  EXPECT_EQ(merged.info().meta.at("schema_version"), std::to_string(kCampaignSchemaVersion));
  EXPECT_EQ(merged.info().meta.at("ny"), "3");
  EXPECT_EQ(merged.model(), schema1_model());
  expect_same_runs(merged.runs(), all);
  // A campaign of another model does not resume into it.
  const auto pair = load_campaign(w.campaign("p.yaml", other_model_campaign("duffing-pair-step.yaml", "[1.0, 2.0]")));
  const std::string e = error_of([&] { run_campaign(pair, options(w.dir / "old.db")); });
  EXPECT_NE(e.find("model 'qtw'"), std::string::npos) << e;
  EXPECT_NE(e.find("model 'duffing-pair'"), std::string::npos) << e;
}
