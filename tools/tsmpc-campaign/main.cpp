// tsmpc-campaign: Monte Carlo campaigns of in-process closed loops into one SQLite database
// (common/campaign/runner.hpp for what a run computes, spec.hpp for the campaign file).
//   tsmpc-campaign run CAMPAIGN.yaml --out campaign.db [--samples N] [--jobs J] [--shard i/N]
//                      [--trajectories] [--tunings-only] [--progress-interval S] [-q]
//   tsmpc-campaign merge OUT.db IN.db...
// Exit codes (proc/exit_code.hpp): ok when done; bad_input for bad options, a campaign file it
// cannot load and a merge refused (a database of another campaign, ...); failure for an error
// while running; interrupted when stopped by SIGINT/SIGTERM (every finished run is written; run
// the same command again to resume).
#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>
#include <cstdio>

#include "campaign/runner.hpp"
#include "proc/exit_code.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }
int cmd_merge(const std::vector<std::string>& merge_in, const std::string& merge_out) {
  using namespace tsmpc::campaign;
  std::vector<std::filesystem::path> in(merge_in.begin(), merge_in.end());
  const MergeSummary s = merge(in, merge_out);
  std::printf("tsmpc-campaign: merged %lld databases into %s: %lld runs added, %lld already there, %lld trajectory rows\n",
              static_cast<long long>(s.inputs), merge_out.c_str(), static_cast<long long>(s.runs_added),
              static_cast<long long>(s.runs_same), static_cast<long long>(s.trajectory_rows));
  return to_int(tsmpc::ExitCode::ok);
}

// Progress and log lines on stderr unless quiet; SIGINT/SIGTERM stop the runs (resumable).
void wire(tsmpc::campaign::RunOptions& opt, bool quiet) {
  using namespace tsmpc::campaign;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  opt.stop = &g_stop;
  opt.log = [quiet](const std::string& m) {
    if (!quiet) std::fprintf(stderr, "tsmpc-campaign: %s\n", m.c_str());
  };
  if (!quiet)
    opt.progress = [](const Progress& p) {
      if (p.todo == 0) return;
      std::fprintf(stderr, "tsmpc-campaign: %lld/%lld runs (%.1f %%), %.1f runs/s, %lld failed, ETA %.1f s\n",
                   static_cast<long long>(p.done), static_cast<long long>(p.todo),
                   p.todo > 0 ? 100.0 * double(p.done) / double(p.todo) : 100.0, p.runs_per_s,
                   static_cast<long long>(p.failed), p.eta_s);
    };
}

void print_summary(const tsmpc::campaign::CampaignSpec& spec, const tsmpc::campaign::RunOptions& opt,
                   const tsmpc::campaign::RunSummary& s, const std::string& out) {
  std::printf("tsmpc-campaign: %s shard %d/%d: %lld runs, %lld already in %s, %lld run now (%lld failed) in %.2f s "
              "(%.1f runs/s, %.0f steps/s, %d jobs; tunings %.2f s)%s\n",
              spec.name.c_str(), opt.shard.index, opt.shard.count, static_cast<long long>(s.total),
              static_cast<long long>(s.skipped), out.c_str(), static_cast<long long>(s.done),
              static_cast<long long>(s.failed), s.run_s, s.run_s > 0 ? double(s.done) / s.run_s : 0.0,
              s.run_s > 0 ? double(s.steps) / s.run_s : 0.0, s.jobs, s.resolve_s,
              s.complete ? ""
              : opt.tunings_only ? " - tunings stored (--tunings-only): give each shard a copy of this database"
                                 : " - incomplete: run the same command again to resume");
}

}  // namespace

int main(int argc, char** argv) {
  using namespace tsmpc::campaign;
  CLI::App app{"tsmpc-campaign: Monte Carlo campaigns of TSMPC closed loops"};
  app.require_subcommand(1);

  auto* run = app.add_subcommand("run", "run (or resume) a campaign into a database");
  std::string campaign_file, shard_text = "1/1";
  RunOptions opt;
  std::string out;
  bool quiet = false;
  run->add_option("campaign", campaign_file, "campaign file (YAML)")->required();
  run->add_option("--out", out, "campaign database (created, or resumed when it exists)")->required();
  run->add_option("--samples", opt.samples, "number of samples (lhs; overrides the file's samples:)");
  run->add_option("--jobs", opt.jobs, "worker threads (0 = all cores)");
  run->add_option("--shard", shard_text, "run shard i of N (1-based, 1 <= i <= N): samples s with s mod N = i - 1");
  run->add_flag("--trajectories", opt.trajectories, "also store every run's per-step trajectory");
  run->add_flag("--tunings-only", opt.tunings_only, "resolve and store the tunings, run nothing (a database to give each shard)");
  run->add_option("--progress-interval", opt.progress_interval_s, "seconds between progress lines on stderr");
  run->add_flag("-q,--quiet", quiet, "no progress");

  auto* mrg = app.add_subcommand("merge", "merge campaign databases (shards) into one");
  std::string merge_out;
  std::vector<std::string> merge_in;
  mrg->add_option("out", merge_out, "output database (created, or added to)")->required();
  mrg->add_option("inputs", merge_in, "input databases")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }

  using tsmpc::ExitCode;
  ExitCode on_error = ExitCode::bad_input;  // until the campaign runs: the options and the inputs
  try {
    if (*mrg) return cmd_merge(merge_in, merge_out);
    if (opt.samples < 0 || (run->count("--samples") && opt.samples < 1))
      throw std::invalid_argument("--samples: must be >= 1, got " + std::to_string(opt.samples));
    if (!(opt.progress_interval_s >= 0)) throw std::invalid_argument("--progress-interval: must be >= 0");
    opt.shard = parse_shard(shard_text);
    opt.out = out;
    const CampaignSpec spec = load_campaign(campaign_file);
    wire(opt, quiet);
    check_campaign_inputs(spec, opt);  // another campaign's or another model's database is bad input
    on_error = ExitCode::failure;
    const RunSummary s = run_campaign(spec, opt);
    print_summary(spec, opt, s, out);
    if (g_stop.load() && !s.complete) return to_int(ExitCode::interrupted);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-campaign: error: %s\n", e.what());
    return to_int(on_error);
  }
  return to_int(ExitCode::ok);
}
