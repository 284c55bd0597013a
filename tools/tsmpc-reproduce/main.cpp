// tsmpc-reproduce: the paper's experiment in one command (see reproduce.hpp, docs/reproduction.md).
//   tsmpc-reproduce [--config deploy/config/paper-step.yaml] [--out-doc docs/reproduction.md]
//                   [--work runs/reproduce] [--domain N] [--pso-population P --pso-iterations I
//                   --seed S] [--steps N] [--bin-dir DIR] [--robustness-campaign FILE]
//                   [--robustness-samples N]
// Run from the repository root (the Compose file's relative paths resolve there).
// Exit codes: 0 ok, 1 a step failed (message on stderr), 2 bad command line, configuration or
// campaign (one whose base flies another model than --config's).
#include <CLI/CLI.hpp>

#include <filesystem>
#include <string>

#include "proc/cli.hpp"
#include "proc/exit_code.hpp"
#include "proc/process.hpp"
#include "reproduce.hpp"

namespace {

std::string quote(const std::string& a) {
  if (!a.empty() && a.find_first_of(" \t\"'\\$") == std::string::npos) return a;
  std::string q = "'";
  for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

int main(int argc, char** argv) {
  tsmpc::reproduce::Options o;
  std::string config = o.config.string(), out_doc = o.out_doc.string(), work = o.work.string(),
              figures, compose = o.compose.string(), bin_dir;
  CLI::App app{"tsmpc-reproduce: tune (analytical and PSO), run each tuning on the distributed system, analyse, "
               "and write the paper's Tables I-IV and Figures 3-4 into a Markdown report (for a model other than "
               "the paper's qtw: a study report, one index table per output)"};
  app.add_option("--config", config, "system configuration (YAML)")->capture_default_str();
  app.add_option("--out-doc", out_doc, "Markdown report to write")->capture_default_str();
  app.add_option("--figures-dir", figures, "where the PNGs go (default: <report dir>/figures)");
  app.add_option("--work", work, "work directory: tuning files, system files, run databases, logs")
      ->capture_default_str();
  app.add_option("--compose", compose, "Compose file run by tsmpc-launch")->capture_default_str();
  app.add_option("--domain", o.domain, "DDS domain id of the runs (default: TSMPC_DOMAIN if set)")
      ->check(CLI::Range(0, 232))
      ->envname(tsmpc::cli::environment_variable("--domain"))
      ->capture_default_str();
  app.add_option("--pso-population", o.pso_population, "PSO particles")->check(tsmpc::cli::at_least(1))->capture_default_str();
  app.add_option("--pso-iterations", o.pso_iterations, "PSO iterations")->check(tsmpc::cli::at_least(0))->capture_default_str();
  app.add_option("--seed", o.seed, "PSO seed")->capture_default_str();
  app.add_option("--pso-threads", o.pso_threads, "PSO evaluation threads (0 = all cores; no effect on the result)")
      ->capture_default_str();
  app.add_option("--steps", o.steps, "samples per run (0 = the configuration's scenario.steps)")
      ->check(tsmpc::cli::at_least(0))->capture_default_str();
  app.add_option("--bin-dir", bin_dir, "directory of tsmpc-launch and the services (default: this program's)");
  app.add_option("--run-timeout", o.run_timeout_s, "seconds per distributed run before it is stopped")
      ->check(tsmpc::cli::positive())->capture_default_str();
  std::string robustness_campaign = o.robustness_campaign.string();
  app.add_option("--robustness-campaign", robustness_campaign, "campaign of the robustness section (its base must fly --config's model)")
      ->capture_default_str();
  app.add_flag("!--no-certificate-bisect", o.certificate_bisect,
               "blended-loop certificates without the decay-rate bisection (one LMI solve per condition)");
  app.add_option("--robustness-samples", o.robustness_samples,
                 "samples per tuning of that campaign (0 = skip the section)")
      ->check(tsmpc::cli::at_least(0))->capture_default_str();
  app.add_flag("-q,--quiet", o.quiet, "no progress lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }
  o.config = config;
  o.out_doc = out_doc;
  o.work = work;
  o.figures_dir = figures;
  o.compose = compose;
  o.robustness_campaign = robustness_campaign;
  o.bin_dir = bin_dir.empty() ? tsmpc::proc::self_dir() : std::filesystem::path(bin_dir);
  o.command_line = "tsmpc-reproduce";
  for (int i = 1; i < argc; ++i) o.command_line += " " + quote(argv[i]);
  return tsmpc::reproduce::run(o);
}
