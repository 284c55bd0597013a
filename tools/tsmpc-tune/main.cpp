// tsmpc-tune: tunes the four local MPCs of a configuration and writes a tuning file that
// tsmpc-sim (--tuning FILE) and the configuration loader (tuning: {file: FILE}) accept.
//   tsmpc-tune analytical --config FILE --out tuned.yaml [--explain] [settings]
//   tsmpc-tune pso        --config FILE --out tuned.yaml [--seed N --population P --iterations I]
//   tsmpc-tune certify    TUNING.yaml --config FILE [--tolerance T --margin M --no-bisect ...]
// Exit codes (proc/exit_code.hpp): bad_input for bad options or a configuration it cannot load;
// failure when tuning fails (a bad setting, uncontrollable model, SDP failure); no error leaves an output
// file (write_tuning_file is atomic and runs only after success). certify exits ok when certified,
// failure when not certified, bad_input for bad input or anything else that prevents a verdict.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "control/config.hpp"
#include "model/limits.hpp"
#include "tuning/analytical.hpp"
#include "tuning/certify.hpp"
#include "tuning/pso.hpp"
#include "proc/exit_code.hpp"
#include "tuning/report.hpp"

namespace {

using tsmpc::ExitCode;

int fail(const std::string& msg, ExitCode code) {
  std::fprintf(stderr, "tsmpc-tune: error: %s\n", msg.c_str());
  return to_int(code);
}

void print_progress(const tsmpc::tuning::CertifyProgress& p) {
  std::fprintf(stderr, "certify: %-40s solve %2d  a = %.6f  %s  bracket [%.6f, %.6f]  %.2f s\n",
               tsmpc::tuning::to_string(p.condition), p.solve, p.alpha, p.verified ? "holds   " : "no      ", p.lo,
               p.hi, p.elapsed_s);
}

/// The certificate of a tuning, into the diagnostics of the file the tuner writes, and one line on
/// stderr. A failure of the certificate does not fail the tuning: it is reported instead.
void add_certificate(const tsmpc::control::SystemConfig& cfg, const tsmpc::control::TuningSet& t, YAML::Node& extra) {
  using namespace tsmpc;
  try {
    tuning::CertifySettings s;
    s.stop_at_first = true;  // the most conservative condition that holds, with its decay rate
    s.counterexample_first = true;
    const tuning::CertifyResult c = tuning::certify(tuning::blended_loop(cfg, t), s);
    extra["diagnostics"]["certificate"] = tuning::certificate_yaml(c);
    std::fprintf(stderr, "  blended loop: %s (%.2f s)\n", c.verdict.c_str(), c.seconds);
  } catch (const std::exception& e) {
    extra["diagnostics"]["certificate"]["error"] = e.what();
    std::fprintf(stderr, "  blended loop: no certificate: %s\n", e.what());
  }
}

// Every option of the three subcommands.
struct Cli {
  std::string config_path, out_path;
  tsmpc::tuning::AnalyticalSettings as;
  bool explain = false;
  std::string scale = "none";
  tsmpc::tuning::PsoSettings ps;
  bool quiet = false;
  tsmpc::tuning::CertifySettings cs;
  std::string tuning_path;
  bool no_bisect = false, no_scaling = false, allow_foreign = false;
  std::vector<double> premise_step;
};

CLI::App* add_analytical(CLI::App& app, Cli& c) {
  auto& as = c.as;
  auto* an = app.add_subcommand("analytical", "the paper's analytical tuner (sec. III): Nc, Np, lambda per region");
  an->add_option("--config", c.config_path, "system configuration (YAML)")->required();
  an->add_option("--out", c.out_path, "tuning file to write")->required();
  an->add_flag("--explain", c.explain, "print the derivation of every step for every region");
  an->add_option("--np0", as.np0, "Np0: prediction horizon of H in III-A")->capture_default_str();
  an->add_option("--nc0", as.nc0, "Nc0: control horizon of H in III-A")->capture_default_str();
  an->add_option("--lambda0", as.lambda0, "lambda on every move inside H in III-A")->capture_default_str();
  an->add_option("--input-scale", c.scale, "input scaling of H in III-A: none (N m) or umax (u / u_max)")
      ->check(CLI::IsMember({"none", "umax"}))
      ->capture_default_str();
  an->add_option("--np-min", as.np_min, "smallest candidate Np (0 = Nc + 1)")->capture_default_str();
  an->add_option("--np-max", as.np_max, "largest candidate Np")->capture_default_str();
  an->add_option("--rho-tol", as.rho_tolerance, "fallback: smallest Np with rho <= min rho + tol")
      ->capture_default_str();
  an->add_option("--gamma-max", as.gamma_max, "bound on gamma in eq. (15)")->capture_default_str();
  an->add_option("--threads", as.threads, "threads for the four regions (0 = all cores, 1 = sequential)")
      ->capture_default_str();
  an->add_option("--lambda-factor", as.lambda_factor, "Rbar_opt = factor * Phi'Phi (eq. 21: 0.5)")
      ->capture_default_str();
  return an;
}

CLI::App* add_pso(CLI::App& app, Cli& c) {
  auto& ps = c.ps;
  auto* pso = app.add_subcommand("pso", "particle swarm baseline over lambda (Nc, Np fixed)");
  pso->add_option("--config", c.config_path, "system configuration (YAML)")->required();
  pso->add_option("--out", c.out_path, "tuning file to write")->required();
  pso->add_option("--seed", ps.seed, "std::mt19937_64 seed")->capture_default_str();
  pso->add_option("--population", ps.population, "particles")->capture_default_str();
  pso->add_option("--iterations", ps.iterations, "swarm iterations")->capture_default_str();
  pso->add_option("--log10-min", ps.log10_min, "lower bound of log10 lambda")->capture_default_str();
  pso->add_option("--log10-max", ps.log10_max, "upper bound of log10 lambda")->capture_default_str();
  pso->add_option("--nc", ps.nc, "fixed control horizon")->capture_default_str();
  pso->add_option("--np", ps.np, "fixed prediction horizon")->capture_default_str();
  pso->add_option("--threads", ps.threads, "evaluation threads (0 = all cores)")->capture_default_str();
  pso->add_option("--energy-weight", ps.cost.energy_weight, "weight of the control energy in the cost")
      ->capture_default_str();
  pso->add_flag("-q,--quiet", c.quiet, "no progress lines on stderr");
  return pso;
}

CLI::App* add_certify(CLI::App& app, Cli& c) {
  auto& cs = c.cs;
  auto* cert = app.add_subcommand("certify", "stability certificate of the blended loop of a tuning (LMIs, DSDP)");
  cert->add_option("tuning", c.tuning_path, "tuning file (as tsmpc-tune writes it)")->required();
  cert->add_option("--config", c.config_path, "system configuration (YAML)")->required();
  cert->add_option("--tolerance", cs.alpha_tolerance, "bisection tolerance on the decay rate")->capture_default_str();
  cert->add_option("--margin", cs.margin, "a posteriori check: lambda_min of every LMI matrix >= margin * norm")
      ->capture_default_str();
  cert->add_flag("--allow-foreign-tuning", c.allow_foreign, "use a tuning file derived for another configuration (its inputs: Ts, model, parameters)");
  cert->add_flag("--no-bisect", c.no_bisect, "only the test at decay rate 1 (no best decay rate)");
  cert->add_flag("--no-scaling", c.no_scaling, "no diagonal balancing of the state");
  cert->add_flag("--stop-at-first", cs.stop_at_first, "stop at the first (most conservative) condition that holds");
  cert->add_flag("--counterexample-first", cs.counterexample_first,
                 "search a growing membership sequence before the LMIs and skip them when one is found");
  cert->add_option("--periodic-length", cs.periodic_length, "longest membership period of the counterexample search")
      ->capture_default_str();
  cert->add_option("--max-premise-step", c.premise_step,
                   "also search growing sequences whose premises change by at most these amounts per sample, one "
                   "per premise in the model's units (the quad-tilt-wing's theta1,theta2 in rad/s: 0.29,0.1)")
      ->expected(1, tsmpc::model::kMaxPremises)
      ->delimiter(',');
  cert->add_option("--max-grid-points", cs.max_grid_points, "coarsen every membership grid to at most this many points")
      ->capture_default_str();
  cert->add_option("--max-sequences", cs.max_sequences,
                   "shorten the periodic searches' grid, then their period, to at most this many sequences")
      ->capture_default_str();
  cert->add_flag("-q,--quiet", c.quiet, "no progress lines on stderr");
  return cert;
}

int run_certify(Cli& c) {
  using namespace tsmpc;
  auto& cs = c.cs;
  cs.bisect = !c.no_bisect;
  cs.scale_states = !c.no_scaling;
  control::SystemConfig cfg;
  control::TuningSet t;
  tuning::BlendedLoop loop;
  try {
    cfg = control::load_system_config(c.config_path);
    t = control::load_tuning_file(c.tuning_path, cfg, c.allow_foreign);
    loop = tuning::blended_loop(cfg, t);
    if (!c.premise_step.empty()) {
      const auto& zs = cfg.model->premises();
      if (c.premise_step.size() != zs.size())
        throw std::invalid_argument("--max-premise-step: " + std::to_string(c.premise_step.size()) +
                                    " steps; model '" + cfg.model->name() + "' has " + std::to_string(zs.size()) +
                                    " premises, one step each");
      for (std::size_t p = 0; p < zs.size(); ++p) {
        if (!(c.premise_step[p] > 0))
          throw std::invalid_argument("--max-premise-step: the step of " + zs[p].name + " must be > 0");
        cs.max_weight_step.push_back(std::min(1.0, c.premise_step[p] / (zs[p].max - zs[p].min)));
      }
    }
    tuning::validate(cs);
  } catch (const std::exception& e) {
    return fail(e.what(), ExitCode::bad_input);
  }
  try {
    std::fprintf(stderr, "tsmpc-tune: certifying %s (method %s) on %s\n", c.tuning_path.c_str(), t.method.c_str(),
                 c.config_path.c_str());
    const tuning::CertifyResult r =
        tuning::certify(loop, cs, c.quiet ? std::function<void(const tuning::CertifyProgress&)>{} : print_progress);
    std::cout << tuning::certificate_text(r) << std::flush;
    return to_int(r.certified ? ExitCode::ok : ExitCode::failure);
  } catch (const std::exception& e) {
    return fail(std::string("no verdict: ") + e.what(), ExitCode::bad_input);
  }
}

// Throws on a failed tuning; writes the tuning file only after success.
void run_analytical(const tsmpc::control::SystemConfig& cfg, Cli& c) {
  using namespace tsmpc;
  if (c.scale == "umax")
    c.as.input_scale = cfg.bounds.u_min.cwiseAbs().cwiseMax(cfg.bounds.u_max.cwiseAbs());
  const tuning::AnalyticalResult r = tuning::tune_analytical(cfg, c.as);
  if (c.explain) std::cout << tuning::explain(r) << std::flush;
  YAML::Node extra = tuning::analytical_extra(cfg, r);
  std::fprintf(stderr, "tsmpc-tune: analytical tuning of %zu regions in %.3f ms -> %s\n", r.regions.size(),
               1e3 * r.wall_time_s, c.out_path.c_str());
  for (const auto& g : r.regions)
    std::fprintf(stderr, "  OA%d: Nc=%d Np=%d (%s) rho=%.6f\n", g.region, g.tuning.nc, g.tuning.np, g.np.rule.c_str(),
                 g.rho);
  add_certificate(cfg, r.tuning, extra);
  control::write_tuning_file(c.out_path, r.tuning, extra);
}

// Throws on a failed tuning; writes the tuning file only after success.
void run_swarm(const tsmpc::control::SystemConfig& cfg, const Cli& c) {
  using namespace tsmpc;
  auto progress = [&](const tuning::PsoProgress& p) {
    if (c.quiet) return;
    std::fprintf(stderr, "pso: iteration %3d/%d  best cost %.6f  evaluations %ld  elapsed %.2f s\n", p.iteration,
                 p.iterations, p.best_cost, p.evaluations, p.elapsed_s);
  };
  const tuning::PsoResult r = tuning::run_pso(cfg, c.ps, progress);
  YAML::Node extra = tuning::pso_extra(cfg, r);
  std::fprintf(stderr, "tsmpc-tune: pso best cost %.6f after %ld closed-loop simulations on %d threads in %.2f s -> %s\n",
               r.best_cost, r.simulations, r.threads, r.wall_time_s, c.out_path.c_str());
  add_certificate(cfg, r.tuning, extra);
  control::write_tuning_file(c.out_path, r.tuning, extra);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace tsmpc;
  if (argc >= 2 && argv[1][0] != '-') {
    const std::string m = argv[1];
    if (m != "analytical" && m != "pso" && m != "certify")
      return fail("unknown method '" + m + "' (expected 'analytical', 'pso' or 'certify')", ExitCode::bad_input);
  }
  CLI::App app{"tsmpc-tune: tuning of the TSMPC local controllers (analytical per the paper, or PSO)"};
  app.require_subcommand(1);
  Cli c;
  auto* an = add_analytical(app, c);
  add_pso(app, c);
  auto* cert = add_certify(app, c);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }
  if (cert->parsed()) return run_certify(c);

  control::SystemConfig cfg;
  try {
    cfg = control::load_system_config(c.config_path);
  } catch (const std::exception& e) {
    return fail(e.what(), ExitCode::bad_input);
  }
  try {
    if (an->parsed())
      run_analytical(cfg, c);
    else
      run_swarm(cfg, c);
  } catch (const tsmpc::tuning::SettingsError& e) {
    return fail(e.what(), ExitCode::bad_input);
  } catch (const std::exception& e) {
    return fail(e.what(), ExitCode::failure);
  }
  return to_int(ExitCode::ok);
}
