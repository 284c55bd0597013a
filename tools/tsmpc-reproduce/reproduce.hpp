#pragma once
// tsmpc-reproduce: the paper's experiment end to end (docs/reproduction.md is its output), on the
// paper's model (the built-in qtw) or on any other (a study report, docs/models.md).
//   1. tune: analytical (the tuner's own Nc, Np, lambda), analytical lambda at Table I's
//      horizons (Nc 5, Np 29), PSO at the same horizons (seeded); tuning files in the work dir;
//   2. run each tuning on the distributed system (tsmpc-launch up, lockstep), one db per run;
//   3. analyse (analyze_run), compare (compare_runs), plot (plot_compare);
//   4. beyond the paper: the robustness campaign, in-process, a small sample count (robustness.hpp);
//   5. write the Markdown report: Table I, Tables II-IV next to the paper's values, Figures 3-4,
//      the discussion, the robustness table, and a last section with what is not reproducible
//      (timings, run ids). Another model has no published values: its study report (study.cpp)
//      has the tunings of its V regions, one index table per output with the three runs side by
//      side, the figures, the robustness table and the same last section.
// All logic of tuning, running, analysing and plotting lives in the libraries and tools it calls.
#include <cstdint>
#include <filesystem>
#include <string>

namespace tsmpc::reproduce {

struct Options {
  std::filesystem::path config = "deploy/config/paper-step.yaml";
  std::filesystem::path out_doc = "docs/reproduction.md";
  std::filesystem::path figures_dir;  ///< empty: <directory of out_doc>/figures
  std::filesystem::path work = "runs/reproduce";
  std::filesystem::path compose = "deploy/compose.yaml";
  std::filesystem::path bin_dir;  ///< empty: the directory of this executable
  int domain = 58;  ///< a DDS domain of its own, not the deployment default 0 (the test uses 57)
  int pso_population = 20;
  int pso_iterations = 50;
  std::uint64_t seed = 1;
  int pso_threads = 0;
  int steps = 0;              ///< 0: the configuration's scenario.steps
  double run_timeout_s = 900;  ///< per distributed run
  std::filesystem::path robustness_campaign = "deploy/campaigns/robustness.yaml";  ///< "Beyond the paper"
  std::int64_t robustness_samples = 30;  ///< samples per tuning of that campaign; 0 = skip the section
  bool certificate_bisect = true;  ///< false: the blended-loop certificates without the decay-rate bisection
  bool quiet = false;
  std::string command_line;  ///< as typed, recorded in the report
};

/// Heading of the report's last section: everything from it on may differ between two runs of
/// the same command (wall times, run ids, QP solve times); everything before it may not.
inline constexpr const char* kVolatileHeading = "## Timing and run records";

/// Runs the pipeline; returns the process exit code (ExitCode::ok, bad_input when the
/// configuration or the campaign is refused, e.g. a campaign of another model, or failure when a
/// step failed). Progress and errors go to stderr.
int run(const Options& o);

}  // namespace tsmpc::reproduce
