// Tests of the analytical tuner (paper sec. III) and the PSO baseline.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>

#include "../control/default_config.hpp"
#include "control/config.hpp"
#include "control/prediction.hpp"
#include "tuning/analytical.hpp"
#include "tuning/erank.hpp"
#include "tuning/pso.hpp"
#include "tuning/report.hpp"
#include "tuning/sdp.hpp"

using namespace tsmpc;
using tsmpc::test::default_config;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

/// Phi built independently of control::prediction_matrices: column (move j, input i) is the
/// output response y(1..Np) of the augmented model to a unit impulse of du_i at sample j,
/// obtained by simulating x(k+1) = A x(k) + B du(k), y(k) = C x(k) from x(0) = 0.
MatrixXd phi_by_simulation(const control::AugmentedModel& a, int np, int nc) {
  const int ny = static_cast<int>(a.C.rows()), nu = static_cast<int>(a.B.cols());
  MatrixXd Phi(ny * np, nu * nc);
  for (int j = 0; j < nc; ++j)
    for (int i = 0; i < nu; ++i) {
      VectorXd x = VectorXd::Zero(a.A.rows());
      for (int k = 0; k < np; ++k) {  // x(k+1) from x(k); y(k+1) is prediction row block k
        VectorXd du = VectorXd::Zero(nu);
        if (k == j) du[i] = 1.0;
        x = a.A * x + a.B * du;
        Phi.block(k * ny, j * nu + i, ny, 1) = a.C * x;
      }
    }
  return Phi;
}

}  // namespace

// ---------------------------------------------------------------- effective rank
TEST(EffectiveRank, IdentityHasFullRank) {
  for (int n : {1, 3, 7, 30}) EXPECT_NEAR(tuning::effective_rank(MatrixXd::Identity(n, n)).erank, n, 1e-12 * n);
}

TEST(EffectiveRank, RankOneIsOne) {
  const VectorXd u = VectorXd::LinSpaced(6, 1.0, 2.0), v = VectorXd::LinSpaced(6, -1.0, 3.0);
  const auto r = tuning::effective_rank(u * v.transpose());
  EXPECT_NEAR(r.erank, 1.0, 1e-9);  // the other singular values are round-off
  const auto s = tuning::effective_rank_of_spectrum((VectorXd(3) << 0.0, 4.0, 0.0).finished());
  EXPECT_DOUBLE_EQ(s.erank, 1.0);  // 0 ln 0 = 0
  EXPECT_DOUBLE_EQ(s.entropy, 0.0);
}

TEST(EffectiveRank, KnownSpectrumByHand) {
  // sigma = (3, 1): p = (3/4, 1/4), E = -(3/4 ln 3/4 + 1/4 ln 1/4) = ln 4 - (3/4) ln 3.
  const auto r = tuning::effective_rank_of_spectrum((VectorXd(2) << 1.0, 3.0).finished());
  EXPECT_DOUBLE_EQ(r.sigma[0], 3.0);  // sorted descending
  EXPECT_DOUBLE_EQ(r.p[0], 0.75);
  EXPECT_NEAR(r.entropy, std::log(4.0) - 0.75 * std::log(3.0), 1e-15);
  EXPECT_NEAR(r.erank, 4.0 / std::pow(3.0, 0.75), 1e-14);
  // sigma, not sigma^2: with sigma^2 = (9, 1) the answer would differ.
  EXPECT_GT(std::abs(r.erank - tuning::effective_rank_of_spectrum((VectorXd(2) << 9.0, 1.0).finished()).erank), 0.2);
}

TEST(EffectiveRank, MatchesDefinitionOnRandomMatrix) {
  std::mt19937_64 g(5);
  std::normal_distribution<double> N;
  MatrixXd M(8, 5);
  for (int i = 0; i < M.size(); ++i) M.data()[i] = N(g);
  const VectorXd sv = Eigen::JacobiSVD<MatrixXd>(M).singularValues();
  double E = 0.0;
  for (int k = 0; k < sv.size(); ++k) {
    const double p = sv[k] / sv.sum();
    E -= p * std::log(p);
  }
  const auto r = tuning::effective_rank(M);
  EXPECT_NEAR(r.entropy, E, 1e-13);
  EXPECT_NEAR(r.erank, std::exp(E), 1e-12);
  EXPECT_NEAR(r.p.sum(), 1.0, 1e-15);
}

TEST(EffectiveRank, RejectsBadSpectra) {
  EXPECT_THROW(tuning::effective_rank_of_spectrum(VectorXd()), std::invalid_argument);
  EXPECT_THROW(tuning::effective_rank_of_spectrum(VectorXd::Zero(3)), std::invalid_argument);
  EXPECT_THROW(tuning::effective_rank_of_spectrum((VectorXd(2) << 1.0, -1.0).finished()), std::invalid_argument);
}

// ---------------------------------------------------------------- SDP of eq. (16)
namespace {
void expect_sdp_matches_closed_form(const MatrixXd& A, const MatrixXd& B) {
  const auto sdp = tuning::solve_norm_lmi(A, B);
  const auto cf = tuning::norm_lmi_closed_form(A, B);
  EXPECT_NEAR(sdp.gamma, cf.gamma, 1e-6 * cf.gamma);
  EXPECT_GE(sdp.gamma, cf.gamma * (1.0 - 1e-12));  // nothing beats the closed-form optimum
  // LMI satisfied at the returned (gamma, K): every eigenvalue of the block matrix is negative.
  const VectorXd ev =
      Eigen::SelfAdjointEigenSolver<MatrixXd>(tuning::norm_lmi_block(A, B, sdp.K, sdp.gamma)).eigenvalues();
  EXPECT_LT(ev.maxCoeff(), 0.0);
  EXPECT_LT(tuning::norm2(A - B * sdp.K), sdp.gamma);
  EXPECT_NEAR(tuning::norm2(A - B * sdp.K), cf.gamma, 1e-6 * cf.gamma);
  EXPECT_EQ(sdp.stop_reason, "converged");
}
}  // namespace

TEST(NormLmi, DsdpAgreesWithClosedFormOnEveryRegion) {
  const auto cfg = default_config();
  ASSERT_EQ(cfg.model->nv(), 4);
  for (int j = 1; j <= cfg.model->nv(); ++j) {
    SCOPED_TRACE("region " + std::to_string(j));
    const auto a = tuning::region_model(cfg, j);
    expect_sdp_matches_closed_form(a.A, a.B);
  }
}

TEST(NormLmi, DsdpAgreesWithClosedFormOnRandomPairs) {
  std::mt19937_64 g(11);
  std::normal_distribution<double> N;
  for (int t = 0; t < 5; ++t) {
    MatrixXd A(6, 6), B(6, 2);
    for (int i = 0; i < A.size(); ++i) A.data()[i] = N(g);
    for (int i = 0; i < B.size(); ++i) B.data()[i] = N(g);
    expect_sdp_matches_closed_form(A, B);
  }
}

TEST(NormLmi, ClosedFormIsTheMinimum) {
  // Any other gain does no better than K* = B^+ A.
  const auto a = tuning::region_model(default_config(), 2);
  const auto cf = tuning::norm_lmi_closed_form(a.A, a.B);
  std::mt19937_64 g(3);
  std::normal_distribution<double> N(0.0, 0.05);
  for (int t = 0; t < 20; ++t) {
    MatrixXd dK(cf.K.rows(), cf.K.cols());
    for (int i = 0; i < dK.size(); ++i) dK.data()[i] = N(g);
    EXPECT_GE(tuning::norm2(a.A - a.B * (cf.K + dK)), cf.gamma - 1e-12);
  }
}

// ---------------------------------------------------------------- analytical tuner
TEST(Analytical, LambdaIsHalfDiagonalOfPhiTPhiComputedIndependently) {
  const auto cfg = default_config();
  const auto res = tuning::tune_analytical(cfg);
  ASSERT_EQ(res.regions.size(), 4u);
  for (int j = 0; j < 4; ++j) {
    const auto& r = res.regions[static_cast<std::size_t>(j)];
    const MatrixXd Phi = phi_by_simulation(tuning::region_model(cfg, j + 1), r.tuning.np, r.tuning.nc);
    const VectorXd expected = 0.5 * Phi.colwise().squaredNorm().transpose();
    ASSERT_EQ(r.tuning.lambda.size(), expected.size());
    for (Eigen::Index i = 0; i < expected.size(); ++i) EXPECT_NEAR(r.tuning.lambda[i], expected[i], 1e-10 * expected[i]);
    // the independent Phi also agrees with the core's, as a cross-check of the helper
    const auto p = control::prediction_matrices(tuning::region_model(cfg, j + 1), r.tuning.np, r.tuning.nc);
    EXPECT_LT((p.Phi - Phi).cwiseAbs().maxCoeff(), 1e-12 * Phi.cwiseAbs().maxCoeff());
  }
}

TEST(Analytical, DeterministicAndStableOnDefaultModel) {
  const auto cfg = default_config();
  tuning::AnalyticalSettings seq;
  seq.threads = 1;
  tuning::AnalyticalSettings par;
  par.threads = 4;
  const auto r1 = tuning::tune_analytical(cfg, seq);
  const auto r2 = tuning::tune_analytical(cfg, par);  // regions on threads: same numbers
  ASSERT_EQ(r1.regions.size(), 4u);
  ASSERT_EQ(r2.regions.size(), 4u);
  for (int j = 0; j < 4; ++j) {
    const auto& a = r1.regions[static_cast<std::size_t>(j)];
    const auto& b = r2.regions[static_cast<std::size_t>(j)];
    EXPECT_EQ(a.tuning.region, j + 1);
    EXPECT_EQ(a.tuning.nc, b.tuning.nc);
    EXPECT_EQ(a.tuning.np, b.tuning.np);
    EXPECT_EQ(a.tuning.lambda, b.tuning.lambda);  // bitwise
    EXPECT_EQ(a.rho, b.rho);
    EXPECT_EQ(a.nc.h0.erank, b.nc.h0.erank);
    EXPECT_EQ(a.np.lmi.gamma, b.np.lmi.gamma);
    EXPECT_EQ(a.np.rule, b.np.rule);
    // constraints of the paper and stability of the chosen triple, recomputed with the core
    EXPECT_GE(a.tuning.nc, 1);
    EXPECT_LT(a.tuning.nc, a.tuning.np);
    const auto am = tuning::region_model(cfg, j + 1);
    const auto g = control::unconstrained_gains(am, control::prediction_matrices(am, a.tuning.np, a.tuning.nc),
                                                a.tuning.lambda);
    EXPECT_LT(g.spectral_radius, 1.0) << "region " << j + 1;
    EXPECT_DOUBLE_EQ(g.spectral_radius, a.rho);
    // intermediates are kept and consistent
    EXPECT_EQ(a.nc.h0.sigma.size(), 3 * r1.settings.nc0);
    EXPECT_EQ(a.controllability_rank, 9);
    EXPECT_FALSE(a.np.rule.empty());
    EXPECT_FALSE(a.np.candidates.empty());
    EXPECT_NEAR(a.np.lmi.gamma, a.np.gamma_closed_form, 1e-6 * a.np.gamma_closed_form);
  }
  EXPECT_EQ(r1.tuning.method, "analytical");
}

TEST(Analytical, NcFollowsEffectiveRankOfH) {
  // The tuner's spectrum (symmetric eigensolver) equals an SVD of H built independently.
  const auto cfg = default_config();
  tuning::AnalyticalSettings s;
  const auto am = tuning::region_model(cfg, 1);
  const auto r = tuning::tune_local_model(am, 1, s);
  const MatrixXd Phi = phi_by_simulation(am, s.np0, s.nc0);
  const MatrixXd H = (Phi.transpose() * Phi + s.lambda0 * MatrixXd::Identity(Phi.cols(), Phi.cols())).inverse();
  const auto ref = tuning::effective_rank(H);
  EXPECT_NEAR(r.nc.h0.erank, ref.erank, 1e-8 * ref.erank);
  EXPECT_EQ(r.nc.nc, std::max(1, static_cast<int>(std::lround(ref.erank / 3.0))));
  const VectorXd sv = Eigen::JacobiSVD<MatrixXd>(H).singularValues();
  EXPECT_NEAR(r.nc.cond_h0, sv(0) / sv(sv.size() - 1), 1e-5 * r.nc.cond_h0);
}

TEST(Analytical, TuningFileRoundTripsThroughTheCoreLoaders) {
  const auto cfg = default_config();
  const auto res = tuning::tune_analytical(cfg);
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc_tune_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto file = dir / "tuned.yaml";
  control::write_tuning_file(file.string(), res.tuning, tuning::analytical_extra(cfg, res));
  const auto back = control::load_tuning_file(file.string(), *cfg.model);
  EXPECT_EQ(back.method, "analytical");
  ASSERT_EQ(back.regions.size(), 4u);
  ASSERT_EQ(res.tuning.regions.size(), 4u);
  for (int j = 0; j < 4; ++j) {
    EXPECT_EQ(back.regions[static_cast<std::size_t>(j)].nc, res.tuning.regions[static_cast<std::size_t>(j)].nc);
    EXPECT_EQ(back.regions[static_cast<std::size_t>(j)].np, res.tuning.regions[static_cast<std::size_t>(j)].np);
    EXPECT_EQ(back.regions[static_cast<std::size_t>(j)].lambda, res.tuning.regions[static_cast<std::size_t>(j)].lambda);
  }
  // and through `tuning: {file: ...}` of a system configuration
  std::string text = cfg.source_text;
  const auto pos = text.find("\ntuning:");
  ASSERT_NE(pos, std::string::npos);
  text = text.substr(0, pos) + "\ntuning: {file: tuned.yaml}\n";
  const auto c2 = control::parse_system_config(text, "test", dir.string());
  EXPECT_EQ(c2.tuning.regions[0].lambda, res.tuning.regions[0].lambda);
  std::filesystem::remove_all(dir);
}

TEST(Analytical, RejectsBadSettingsAndUncontrollableModels) {
  const auto cfg = default_config();
  tuning::AnalyticalSettings s;
  s.np0 = 10;
  s.nc0 = 10;
  EXPECT_THROW(tuning::tune_analytical(cfg, s), tuning::TuningError);
  s = {};
  s.lambda0 = 0.0;
  EXPECT_THROW(tuning::tune_analytical(cfg, s), tuning::TuningError);
  auto a = tuning::region_model(cfg, 1);
  a.B.col(2).setZero();  // yaw torque removed: psi cannot be steered
  try {
    tuning::tune_local_model(a, 1, {});
    FAIL() << "expected TuningError";
  } catch (const tuning::TuningError& e) {
    EXPECT_NE(std::string(e.what()).find("not controllable"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- PSO
TEST(Pso, ReproducibleAcrossRunsAndThreadCountsWithNonIncreasingBest) {
  const auto cfg = default_config();
  tuning::PsoSettings s;
  s.population = 6;
  s.iterations = 4;
  s.seed = 42;
  s.threads = 2;
  int calls = 0;
  const auto a = tuning::run_pso(cfg, s, [&](const tuning::PsoProgress& p) {
    EXPECT_EQ(p.iteration, calls);
    ++calls;
  });
  s.threads = 1;
  const auto b = tuning::run_pso(cfg, s);
  EXPECT_EQ(calls, s.iterations + 1);
  EXPECT_EQ(a.simulations, 6 * 5);
  EXPECT_EQ(a.best_cost, b.best_cost);  // bitwise
  EXPECT_EQ(a.history, b.history);
  EXPECT_EQ(a.best_log10, b.best_log10);
  ASSERT_EQ(a.history.size(), 5u);
  for (std::size_t i = 1; i < a.history.size(); ++i) EXPECT_LE(a.history[i], a.history[i - 1]);
  EXPECT_EQ(a.history.back(), a.best_cost);
  EXPECT_TRUE(std::isfinite(a.best_cost));
  ASSERT_EQ(a.tuning.regions.size(), 4u);
  for (const auto& r : a.tuning.regions) {
    EXPECT_EQ(r.nc, 5);
    EXPECT_EQ(r.np, 29);
    EXPECT_EQ(r.lambda.size(), 15);
    for (Eigen::Index i = 0; i < r.lambda.size(); ++i) {
      EXPECT_GE(r.lambda[i], std::pow(10.0, s.log10_min) * (1 - 1e-12));
      EXPECT_LE(r.lambda[i], std::pow(10.0, s.log10_max) * (1 + 1e-12));
      EXPECT_EQ(r.lambda[i], r.lambda[i % 3]);  // repeated over the control horizon
    }
  }
  // the best cost is the cost of the returned tuning, recomputed
  EXPECT_EQ(tuning::closed_loop_cost(cfg, a.tuning, s.cost).total, a.best_cost);
  s.seed = 43;
  EXPECT_NE(tuning::run_pso(cfg, s).best_log10, a.best_log10);
}

TEST(Pso, RejectsBadSettings) {
  tuning::PsoSettings s;
  s.population = 0;
  EXPECT_THROW(tuning::validate(s), tuning::TuningError);
  s = {};
  s.log10_min = 2;
  s.log10_max = 1;
  EXPECT_THROW(tuning::validate(s), tuning::TuningError);
}

TEST(NormLmi, FailsCleanlyOnBadInput) {
  MatrixXd A = MatrixXd::Identity(3, 3), B = MatrixXd::Ones(3, 1);
  A(0, 0) = std::nan("");
  EXPECT_THROW(tuning::solve_norm_lmi(A, B), tuning::TuningError);
  EXPECT_THROW(tuning::solve_norm_lmi(MatrixXd::Identity(3, 3), MatrixXd::Ones(2, 1)), tuning::TuningError);
}

// A tuning file says what it was derived for (inputs); used with another configuration it is
// refused naming the field and both values, unless asked for; a file without inputs (written by
// hand) is taken as it is.
TEST(ForeignTuning, ATuningDerivedForAnotherConfigurationIsRefusedByField) {
  const auto cfg = control::load_system_config(TSMPC_DEFAULT_CONFIG);
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc_foreign_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "t.yaml").string(), plain = (dir / "plain.yaml").string();
  YAML::Node extra;
  extra["inputs"] = tuning::config_inputs(cfg);
  control::write_tuning_file(path, cfg.tuning, extra);
  control::write_tuning_file(plain, cfg.tuning);
  EXPECT_NO_THROW(control::load_tuning_file(path, cfg)) << "the configuration it was derived for";

  std::string text = cfg.source_text;
  const auto at = text.find("Ts: 0.1");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 7, "Ts: 0.05");
  const auto other = control::parse_system_config(text, "other.yaml", TSMPC_SOURCE_DIR "/deploy/config");
  try {
    control::load_tuning_file(path, other);
    ADD_FAILURE() << "a tuning for Ts 0.1 s taken at Ts 0.05 s";
  } catch (const control::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": inputs.Ts: derived for 0.1 s, the configuration has 0.05 s "
                                                "(other.yaml); --allow-foreign-tuning uses it all the same"),
              std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(control::load_tuning_file(path, other, /*allow_foreign=*/true));
  EXPECT_NO_THROW(control::load_tuning_file(plain, other)) << "no inputs: nothing to compare";
  // Another model text or another parameter value, each named.
  YAML::Node file = YAML::LoadFile(path);
  file["inputs"]["vehicle"]["Ixx"] = 0.07;
  EXPECT_EQ(control::foreign_tuning(file, cfg), "inputs.vehicle.Ixx: derived for 0.07, the configuration has 0.03504");
  file = YAML::LoadFile(path);
  file["inputs"]["model_sha256"] = "00";
  EXPECT_EQ(control::foreign_tuning(file, cfg).value_or("").rfind("inputs.model_sha256: derived for 00, ", 0), 0u);

  // The tools: tsmpc-sim and certify refuse it (2), and take it when asked.
  std::ofstream(dir / "other.yaml") << text;  // the built-in model: no relative path to mend
  const std::string other_cfg = (dir / "other.yaml").string(), out = (dir / "run.csv").string();
  const auto sim = [&](const std::string& more) {
    const std::string cmd = std::string(TSMPC_SIM_EXE " --config ") + other_cfg + " --tuning " + path +
                            " --out " + out + " -q " + more + " >/dev/null 2>&1";
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  EXPECT_EQ(sim(""), 2);
  EXPECT_EQ(sim("--allow-foreign-tuning"), 0);
  std::filesystem::remove_all(dir);
}

// ---------------------------------------------------------------- tsmpc-tune CLI
namespace {
int run(const std::string& args) {
  const std::string cmd = std::string(TSMPC_TUNE_EXE) + " " + args + " >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
}  // namespace

TEST(Cli, WritesLoadableFilesAndRefusesBadInput) {
  const auto dir = std::filesystem::temp_directory_path() / ("tsmpc_tune_cli_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string cfg = TSMPC_DEFAULT_CONFIG;
  const auto a = (dir / "a.yaml").string(), p = (dir / "p.yaml").string(), bad = (dir / "bad.yaml").string();
  ASSERT_EQ(run("analytical --config " + cfg + " --out " + a + " --explain"), 0);
  ASSERT_EQ(run("pso --config " + cfg + " --out " + p + " --population 3 --iterations 1 --seed 5 -q"), 0);
  const auto model = control::load_system_config(cfg).model;
  const auto ta = control::load_tuning_file(a, *model), tp = control::load_tuning_file(p, *model);
  EXPECT_EQ(ta.method, "analytical");
  EXPECT_EQ(tp.method, "pso");
  EXPECT_EQ(tp.regions[0].nc, 5);
  const YAML::Node na = YAML::LoadFile(a), np = YAML::LoadFile(p);
  EXPECT_TRUE(na["inputs"] && na["diagnostics"]["regions"] && na["diagnostics"]["wall_time_s"]);
  EXPECT_EQ(np["diagnostics"]["simulations"].as<long>(), 6);
  // Bad input exits 2 (docs/operations.md, exit codes), settings out of range too.
  EXPECT_EQ(run("gradient --config " + cfg + " --out " + bad), 2);
  EXPECT_EQ(run("analytical --config " + cfg + " --out " + bad + " --np0 5 --nc0 5"), 2);
  // In range, but the method finds no candidate (Nc + 1 = 8 > np_max): the tuning fails (1).
  EXPECT_EQ(run("analytical --config " + cfg + " --out " + bad + " --np-max 4"), 1);
  EXPECT_EQ(run("pso --config " + cfg + " --out " + bad + " --population 0"), 2);
  EXPECT_EQ(run("pso --config " + cfg + " --out " + bad + " --np -5"), 2);
  EXPECT_EQ(run("analytical --config /nonexistent.yaml --out " + bad), 2);
  try {
    tuning::PsoSettings s;
    s.np = -5;
    tuning::validate(s);
    ADD_FAILURE() << "np -5 accepted";
  } catch (const tuning::SettingsError& e) {
    EXPECT_NE(std::string(e.what()).find("need 1 <= nc < np, got nc 5, np -5"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(bad));
  EXPECT_FALSE(std::filesystem::exists(bad + ".tmp"));
  std::filesystem::remove_all(dir);
}
