// The control library sized by the model, on a plant that is not the quad-tilt-wing: a Duffing
// oscillator (2 states, 1 input, 1 output, premise z = q^2: 2 vertices) written here as a model
// file (docs/models.md), flown in-process by run_closed_loop with its 2 local controllers, its
// trajectory held to a fine RK4 of its equations written out below; and the refusals of the
// system-file vectors and tuning files not sized for it, each naming the key and both sizes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "control/closed_loop.hpp"
#include "control/config.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
namespace fs = std::filesystem;
using tsmpc::test::Same;
using tsmpc::test::vec;

namespace {

// m q'' = -k q - k3 q^3 - c q' + u; the cubic spring split as (k + k3 z) q with z = q^2 in [0, 1].
const std::string kDuffing = R"yaml(name: duffing
states:
  - {name: q, unit: m, min: -1, max: 1}
  - {name: w, unit: m/s, min: -2, max: 2}
inputs: [{name: f, unit: N}]
outputs: [{name: position, unit: m, expr: "q"}]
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
constexpr double kM = 1.0, kK = 1.0, kK3 = 2.0, kC = 0.5;

// The system file: a step to q = 0.5, then to q = -0.3.
const std::string kSystem = R"yaml(model: duffing.yaml
scenario:
  name: duffing-step
  Ts: 0.1
  steps: 160
  x0: [0, 0]
  u_prev0: [0]
  references:
    - {t: 0.0, y_des: [0.5]}
    - {t: 8.0, y_des: [-0.3]}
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

// The same oscillator without the cubic term: a linear model (no premises), one vertex.
std::string linear_model() {
  std::string t = std::regex_replace(kDuffing, std::regex("name: duffing"), "name: spring");
  t = std::regex_replace(t, std::regex(" - k3\\*q\\^3"), "");
  t = std::regex_replace(t, std::regex("premises:\n[^\n]*\n"), "");
  return std::regex_replace(t, std::regex("\\(k \\+ k3\\*z\\)"), "k");
}

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("tsmpc-other-model-" + std::to_string(::getpid()));
  TempDir() {
    fs::create_directories(path);
    std::ofstream(path / "duffing.yaml") << kDuffing;
    std::ofstream(path / "spring.yaml") << linear_model();
  }
  ~TempDir() { fs::remove_all(path); }
};

SystemConfig load(const std::string& text, const TempDir& dir) { return parse_system_config(text, "test.yaml", dir.path.string()); }

std::string error_of(const std::string& text, const TempDir& dir) {
  try {
    load(text, dir);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

// kSystem with the first match of `re` replaced.
std::string edit(const std::string& re, const std::string& with) {
  return std::regex_replace(kSystem, std::regex(re), with, std::regex_constants::format_first_only);
}

// Fine fixed-step RK4 of the oscillator's equations with f held over dt.
Eigen::Vector2d rk4(Eigen::Vector2d x, double f, double dt, int n, bool cubic = true) {
  const auto rhs = [&](const Eigen::Vector2d& v) {
    return Eigen::Vector2d(v[1], (-kK * v[0] - (cubic ? kK3 * v[0] * v[0] * v[0] : 0.0) - kC * v[1] + f) / kM);
  };
  const double h = dt / n;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d k1 = rhs(x), k2 = rhs(x + 0.5 * h * k1), k3 = rhs(x + 0.5 * h * k2), k4 = rhs(x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}

}  // namespace

TEST(OtherModel, TheSystemFileIsReadWithTheModelsSizes) {
  TempDir dir;
  const SystemConfig c = load(kSystem, dir);
  ASSERT_TRUE(c.model);
  EXPECT_EQ(c.model->name(), "duffing");
  EXPECT_EQ(c.model->nx(), 2);
  EXPECT_EQ(c.model->nu(), 1);
  EXPECT_EQ(c.model->ny(), 1);
  EXPECT_EQ(c.model->np(), 1);
  EXPECT_EQ(c.model->nv(), 2);
  EXPECT_TRUE(Same(c.scenario.x0, vec({0, 0})));
  EXPECT_TRUE(Same(c.scenario.u_prev0, vec({0})));
  EXPECT_TRUE(Same(c.scenario.reference_at(0), vec({0.5})));
  EXPECT_TRUE(Same(c.scenario.reference_at(80), vec({-0.3})));
  EXPECT_TRUE(Same(c.bounds.u_max, vec({2})));
  EXPECT_TRUE(Same(c.bounds.du_min, vec({-0.5})));
  // No x_min/x_max: one unbounded entry per state.
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Same(c.bounds.x_min, vec({-inf, -inf})));
  EXPECT_TRUE(Same(c.bounds.x_max, vec({inf, inf})));
  ASSERT_EQ(c.tuning.regions.size(), 2u);
  EXPECT_TRUE(Same(c.tuning.regions[1].lambda, Eigen::VectorXd::Constant(4, 0.1)));  // n_in = 1 value over Nc = 4
  // The vertex models at z = 0 and z = 1, and their premises.
  const LinearModel v1 = vertex_model(c, 1), v2 = vertex_model(c, 2);
  EXPECT_TRUE(Same(v1.A, (Eigen::Matrix2d() << 0, 1, -kK / kM, -kC / kM).finished()));
  EXPECT_TRUE(Same(v2.A, (Eigen::Matrix2d() << 0, 1, -(kK + kK3) / kM, -kC / kM).finished()));
  EXPECT_TRUE(Same(v1.B, Eigen::Vector2d(0, 1 / kM)));
  EXPECT_TRUE(Same(v1.C, (Eigen::RowVector2d() << 1, 0).finished()));
  EXPECT_TRUE(Same(vertex_premises(c, 1), vec({0})));
  EXPECT_TRUE(Same(vertex_premises(c, 2), vec({1})));
  // The membership map: F0 = (1 - z), F1 = z.
  const MembershipMap mu(*c.model);
  const Memberships m = mu(vec({0.6, -0.4}));
  ASSERT_EQ(m.mu.size(), 2);
  ASSERT_EQ(m.theta.size(), 1);
  EXPECT_DOUBLE_EQ(m.theta[0], 0.36);
  EXPECT_NEAR(m.mu[0], 0.64, 1e-15);
  EXPECT_NEAR(m.mu[1], 0.36, 1e-15);
  EXPECT_FALSE(m.outside());
}

TEST(OtherModel, RunClosedLoopTracksTheReferenceStepsWithTwoLocalControllers) {
  TempDir dir;
  const SystemConfig cfg = load(kSystem, dir);
  const Controllers ctl = make_controllers(cfg, cfg.tuning);
  EXPECT_EQ(ctl.size(), 2u);
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(r.steps.size(), 160u);
  ASSERT_EQ(r.final_state.size(), 2);
  const Eigen::MatrixXd& C = cfg.model->C();
  const double tol = 1e-12;
  int at_rate_limit = 0;
  double mu2_lo = 1, mu2_hi = 0;
  for (const auto& s : r.steps) {
    ASSERT_EQ(s.x.size(), 2);
    ASSERT_EQ(s.x_true.size(), 2);
    ASSERT_EQ(s.y_des.size(), 1);
    ASSERT_EQ(s.u_prev.size(), 1);
    ASSERT_EQ(s.blend.u.size(), 1);
    ASSERT_EQ(s.mem.mu.size(), 2);
    ASSERT_EQ(s.local.size(), 2u);
    ASSERT_EQ(s.status.size(), 2u);
    for (std::size_t j = 0; j < 2; ++j) {
      EXPECT_EQ(s.status[j], UpdateStatus::Ok) << "k=" << s.step << " region " << j + 1;
      ASSERT_EQ(s.local[j].u.size(), 1);
    }
    EXPECT_FALSE(s.blend.degraded);
    EXPECT_EQ(s.blend.regions_mask, 0x3u);
    // the blend is the weighted local commands (eq. 2), within the bounds
    EXPECT_NEAR(s.blend.u[0], s.mem.mu[0] * s.local[0].u[0] + s.mem.mu[1] * s.local[1].u[0], 1e-15);
    const double du = s.blend.u[0] - s.u_prev[0];
    EXPECT_LE(s.blend.u[0], cfg.bounds.u_max[0] + tol);
    EXPECT_GE(s.blend.u[0], cfg.bounds.u_min[0] - tol);
    EXPECT_LE(du, cfg.bounds.du_max[0] + tol);
    EXPECT_GE(du, cfg.bounds.du_min[0] - tol);
    at_rate_limit += std::abs(std::abs(du) - 0.5) < 1e-9;
    // the weights are the model's: (1 - q^2, q^2) of the state the loop received
    EXPECT_NEAR(s.mem.mu[1], std::min(1.0, s.x[0] * s.x[0]), 1e-15);
    if (s.step > 10) {
      mu2_lo = std::min(mu2_lo, s.mem.mu[1]);
      mu2_hi = std::max(mu2_hi, s.mem.mu[1]);
    }
  }
  EXPECT_GT(at_rate_limit, 0) << "the first step is rate-limited";
  EXPECT_GT(mu2_hi - mu2_lo, 0.1) << "both local controllers carry weight that changes with the state";
  // It moved through a transient, then tracks each step to 1 %.
  EXPECT_LT((C * r.steps[3].x_true)(0), 0.5 * 0.5);
  const double y_first = (C * r.steps[79].x_true)(0);
  EXPECT_LT(std::abs(y_first - 0.5), 0.01 * 0.5) << y_first;
  const double y_last = (C * r.final_state)(0);
  EXPECT_LT(std::abs(y_last - -0.3), 0.01 * 0.3) << y_last;
  // The plant is the model file's f integrated by CVODE: a fine RK4 of the equations written here
  // replays the commands to the same trajectory.
  Eigen::Vector2d x(0, 0);
  double worst = 0;
  for (const auto& s : r.steps) {
    worst = std::max(worst, (x - s.x_true).cwiseAbs().maxCoeff());
    x = rk4(x, s.blend.u[0], cfg.scenario.Ts, 1000);
  }
  worst = std::max(worst, (x - r.final_state).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 1e-8);
  // The recording's columns follow the model's names and sizes.
  std::ostringstream csv;
  write_csv(csv, r, *cfg.model);
  const std::string header = csv.str().substr(0, csv.str().find('\n'));
  EXPECT_EQ(header.rfind("step,t,q,w,u1,mu1,mu2,ydes1,z,outside,degraded,oa1_u1,oa1_status,oa1_iter,oa1_solve_us,oa2_u1,"
                         "oa2_status,oa2_iter,oa2_solve_us,q_true,w_true,d1,torque1",
                         0),
            0u)
      << header;
}

TEST(OtherModel, ALinearModelIsOneVertexAndOneController) {
  TempDir dir;
  std::string text = std::regex_replace(kSystem, std::regex("model: duffing.yaml"), "model: spring.yaml");
  text = std::regex_replace(text, std::regex("    - \\{region: 2[^\n]*\n"), "");
  const SystemConfig cfg = load(text, dir);
  ASSERT_EQ(cfg.model->nv(), 1);
  ASSERT_EQ(cfg.model->np(), 0);
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  ASSERT_EQ(r.steps.size(), 160u);
  for (const auto& s : r.steps) {
    ASSERT_EQ(s.mem.mu.size(), 1);
    EXPECT_EQ(s.mem.mu[0], 1.0);
    ASSERT_EQ(s.status.size(), 1u);
    EXPECT_EQ(s.status[0], UpdateStatus::Ok);
    EXPECT_TRUE(Same(s.blend.u, s.local[0].u));  // one controller: its command, unblended
  }
  EXPECT_LT(std::abs(r.steps[79].x_true[0] - 0.5), 0.01 * 0.5);
  EXPECT_LT(std::abs(r.final_state[0] - -0.3), 0.01 * 0.3);
  Eigen::Vector2d x(0, 0);
  double worst = 0;
  for (const auto& s : r.steps) {
    worst = std::max(worst, (x - s.x_true).cwiseAbs().maxCoeff());
    x = rk4(x, s.blend.u[0], cfg.scenario.Ts, 1000, false);
  }
  EXPECT_LT(worst, 1e-8);
}

TEST(OtherModel, PerturbationsAreSizedByTheModelToo) {
  TempDir dir;
  // A constant force inside the input bounds: the integral action of the velocity form rejects it.
  SystemConfig cfg = load(kSystem + "disturbances:\n  - {kind: step, t: 3.05, torque: [0.3]}\n"
                                    "sensors: {bias: [0, 0], noise_sigma: [0, 0], seed: 1}\n",
                          dir);
  ASSERT_EQ(cfg.plant.disturbances.size(), 1u);
  EXPECT_TRUE(Same(cfg.plant.disturbances[0].torque, vec({0.3})));
  cfg.plant.scale["k3"] = 1.5;  // and the plant's spring is not the controllers'
  const ClosedLoopResult r = run_closed_loop(cfg, cfg.tuning);
  EXPECT_TRUE(Same(r.steps[40].disturbance, vec({0.3})));
  double kick = 0;  // the force really moved the output after the first transient
  for (const auto& s : r.steps)
    if (s.t > 3.05 && s.t < 8.0) kick = std::max(kick, std::abs(s.x_true[0] - 0.5));
  EXPECT_GT(kick, 1e-3);
  EXPECT_LT(std::abs(r.steps[79].x_true[0] - 0.5), 1e-3);
  EXPECT_LT(std::abs(r.final_state[0] - -0.3), 1e-3);
}

TEST(OtherModel, VectorsOfTheWrongSizeNameTheKeyAndBothSizes) {
  TempDir dir;
  const auto expect_message = [&](const std::string& text, const std::string& message) {
    const std::string e = error_of(text, dir);
    EXPECT_NE(e.find("test.yaml: " + message), std::string::npos) << e;
  };
  expect_message(edit("x0: \\[0, 0\\]", "x0: [0, 0, 0, 0, 0, 0]"),
                 "scenario.x0: must have 2 entries (one per state of the model), got 6");
  expect_message(edit("u_prev0: \\[0\\]", "u_prev0: [0, 0, 0]"),
                 "scenario.u_prev0: must have 1 entry (one per input of the model), got 3");
  expect_message(edit("y_des: \\[-0.3\\]", "y_des: [-0.3, 0.0]"),
                 "scenario.references[1].y_des: must have 1 entry (one per output of the model), got 2");
  expect_message(edit("u_min: \\[-2\\]", "u_min: [-2, -2]"),
                 "constraints.u_min: must have 1 entry (one per input of the model), got 2");
  expect_message(edit("du_max: \\[0.5\\]", "du_max: []"),
                 "constraints.du_max: must have 1 entry (one per input of the model), got 0");
  expect_message(edit("du_max: \\[0.5\\]\n", "du_max: [0.5]\n  x_min: [-1, -1, -1]\n"),
                 "constraints.x_min: must have 2 entries (one per state of the model), got 3");
  expect_message(kSystem + "disturbances:\n  - {kind: sine, amplitude: [0.1, 0.1, 0.1], frequency_hz: 1}\n",
                 "disturbances[0].amplitude: must have 1 entry (one per input of the model), got 3");
  expect_message(kSystem + "disturbances:\n  - {kind: gust, sigma: [], tau_s: 1}\n",
                 "disturbances[0].sigma: must have 1 entry (one per input of the model), got 0");
  expect_message(kSystem + "sensors: {noise_sigma: [0, 0, 0, 0, 0, 0]}\n",
                 "sensors.noise_sigma: must have 2 entries (one per state of the model), got 6");
  // The quad-tilt-wing's constraints under this model: the first key read names both sizes.
  const std::string qtw_bounds = edit("u_min: \\[-2\\]", "u_min: [-0.1, -0.1, -0.05]");
  expect_message(qtw_bounds, "constraints.u_min: must have 1 entry (one per input of the model), got 3");
}

TEST(OtherModel, TuningsOfTheWrongShapeNameBothCounts) {
  TempDir dir;
  const std::string four = "    - {region: 1, nc: 4, np: 20, lambda: [0.1]}\n    - {region: 2, nc: 4, np: 20, lambda: [0.1]}\n"
                           "    - {region: 3, nc: 4, np: 20, lambda: [0.1]}\n    - {region: 4, nc: 4, np: 20, lambda: [0.1]}\n";
  std::string e = error_of(std::regex_replace(kSystem, std::regex("(    - \\{region: [12][^\n]*\n)+"), four), dir);
  EXPECT_NE(e.find("test.yaml: tuning.regions: must be a list of 2 regions (one per vertex of model 'duffing'), got 4"),
            std::string::npos)
      << e;
  e = error_of(std::regex_replace(kSystem, std::regex("    - \\{region: 2[^\n]*\n"), ""), dir);
  EXPECT_NE(e.find("test.yaml: tuning.regions: must be a list of 2 regions (one per vertex of model 'duffing'), got 1"),
            std::string::npos)
      << e;
  e = error_of(edit("lambda: \\[0.1\\]", "lambda: [0.1, 0.1, 0.1]"), dir);
  EXPECT_NE(e.find("tuning.regions[0].lambda: must have n_in*Nc = 4 (or n_in = 1) values for model 'duffing', got 3"),
            std::string::npos)
      << e;
  e = error_of(edit("region: 2,", "region: 3,"), dir);
  EXPECT_NE(e.find("region must be 1..2"), std::string::npos) << e;
  // A tuning file written for the quad-tilt-wing (4 regions of 3 inputs), loaded for this model.
  const SystemConfig duffing = load(kSystem, dir);
  const SystemConfig qtw = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  const std::string path = (dir.path / "qtw-tuning.yaml").string();
  write_tuning_file(path, qtw.tuning);
  e.clear();
  try {
    load_tuning_file(path, *duffing.model);
  } catch (const ConfigError& err) {
    e = err.what();
  }
  EXPECT_NE(e.find(path + ": regions: must be a list of 2 regions (one per vertex of model 'duffing'), got 4"),
            std::string::npos)
      << e;
  // And through `tuning: {file: ...}`.
  e = error_of(kSystem.substr(0, kSystem.find("tuning:\n")) + "tuning: {file: qtw-tuning.yaml}\n", dir);
  EXPECT_NE(e.find("regions: must be a list of 2 regions (one per vertex of model 'duffing'), got 4"), std::string::npos)
      << e;
  // The controllers of a tuning set of another model's size are refused, naming both counts.
  try {
    make_controllers(duffing, qtw.tuning);
    ADD_FAILURE() << "accepted 4 tunings for 2 vertices";
  } catch (const std::invalid_argument& err) {
    EXPECT_NE(std::string(err.what()).find("a tuning of 4 regions for model 'duffing' of 2 vertices"), std::string::npos)
        << err.what();
  }
}
