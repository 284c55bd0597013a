#pragma once
// The campaign runner: every (sample, tuning) closed loop of a campaign, in-process on J worker
// threads, into one campaign database (campaign_db.hpp).
//
// - Tunings are resolved once, on the calling thread, before any run: a tuning already in the
//   database (a resumed campaign, or a database prepared with tunings_only) is read from it,
//   otherwise it is computed (analytical/PSO on the base configuration as given, a manual
//   lambda, a tuning file), written to the `tunings` table as YAML (17 significant digits), and
//   read back from that text, so a fresh and a resumed campaign run the very same numbers.
// - Runs: run_key "<tuning>/<sample>"; the jobs are the shard's samples in increasing order,
//   each with every tuning in file order, minus the run_keys already in the database. Workers
//   take jobs in that order from one atomic counter; each worker has its own copy of the base
//   configuration and builds the controllers of a tuning once (control::make_controllers),
//   then calls control::run_closed_loop(cfg, controllers) per run with cfg.plant =
//   apply_factors(base plant, sample's values, run_seed(seed, sample)).
// - One writer (the calling thread) commits whatever the workers have finished as one
//   transaction as soon as it arrives (WAL, synchronous=NORMAL): a killed process loses only the
//   runs under way. A stop request (opt.stop, e.g. from SIGINT) lets the workers finish the runs
//   they hold, writes them and returns with complete = false.
// - Shards are 1-based: shard i of N (1 <= i <= N) runs the samples s with s mod N == i - 1
//   (all tunings of a sample in the same shard). Every shard computes the same samples, seeds
//   and (deterministic) tunings, so merged shards equal the unsharded campaign row for row
//   (but wall_us).
//
// Per run (all on the TRUE outputs y = C x of StepRecord::x_true, the model's ny outputs, k = 0..N-1,
// and final_state at k = N; y_des(N) = scenario.reference_at(N)):
//   diverged     run_closed_loop threw (CVODE failed, a non-finite command), a true state is not
//                finite, or max_k max_i |y_i - y_des,i| > failure.divergence_rad. status
//                "diverged" (the exception text in `error`); "error" for any other exception.
//   outside      some sample's memberships were clamped (StepRecord::mem.outside());
//                outside_steps counts them.
//   saturated    longest_saturation > failure.saturation_samples, where longest_saturation is the
//                longest run of consecutive samples in which one blended command u_i(k) lies
//                within saturation_tolerance (u_max,i - u_min,i) of u_min,i or u_max,i.
//   not_settled  metrics::step_indexes(...).settled is false on a channel with a step.
//   indexes      per output i on the segment after the last reference change k0 (the first k from
//                which y_des stays at its final value): step_indexes(y_i[k0..N], Ts, y_i(k0),
//                y_des,i(N)) for RT, ST, OV, SE (NULL where undefined; an output without a step gets
//                only SE = |y_des,i - y_i(N)|); per input j: control_indexes(u_j[0..N-1], Ts,
//                u_prev0,j) for VARU, CSE, CEE.
//   max_abs_error  max over k from k0 + round(settle_window_s / Ts) (at most N) to N of
//                max_i |y_i(k) - y_des,i(k)|.
// Trajectories (optional): one row per sample k = 0..N-1: y (true), y_meas (what the loop
// received), y_des, the blended u and the disturbance d(t_k) on each input.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "campaign/campaign_db.hpp"
#include "campaign/spec.hpp"
#include "control/closed_loop.hpp"

namespace tsmpc::campaign {

struct Shard {
  int index = 1;  ///< i, 1-based
  int count = 1;  ///< N
};
/// Parses "i/N" (1 <= i <= N); throws std::invalid_argument naming --shard otherwise.
Shard parse_shard(const std::string& text);

struct Progress {
  std::int64_t done = 0;     ///< runs written by this call
  std::int64_t todo = 0;     ///< runs this call has to do (total - skipped)
  std::int64_t total = 0;    ///< runs of the shard
  std::int64_t skipped = 0;  ///< already in the database
  std::int64_t failed = 0;   ///< of done, failed == true
  double elapsed_s = 0.0;    ///< since the first run started
  double runs_per_s = 0.0;   ///< done / elapsed_s
  double eta_s = 0.0;        ///< (todo - done) / runs_per_s (0 when unknown)
};

struct RunOptions {
  std::filesystem::path out;        ///< the campaign database (created or resumed)
  std::int64_t samples = 0;         ///< lhs: overrides the file's `samples` when > 0 (grid: must be 0)
  int jobs = 0;                     ///< worker threads, 0 = std::thread::hardware_concurrency()
  Shard shard;                      ///< 1/1 = the whole campaign
  bool trajectories = false;        ///< also store the per-step trajectories
  bool tunings_only = false;        ///< resolve and store the tunings, run nothing
  std::int64_t max_runs = -1;       ///< run at most this many new runs (the first ones of the job order); -1 = all
  double progress_interval_s = 0.5; ///< at most one progress call per interval (and one at the end)
  std::function<void(const Progress&)> progress;  ///< called on the calling thread
  std::function<void(const std::string&)> log;    ///< tuning resolution messages
  const std::atomic<bool>* stop = nullptr;        ///< set from elsewhere: finish the runs under way and return
};

struct RunSummary {
  std::int64_t total = 0;    ///< runs of the shard
  std::int64_t skipped = 0;  ///< already in the database
  std::int64_t done = 0;     ///< written by this call
  std::int64_t failed = 0;   ///< of done
  bool complete = false;     ///< every run of the shard is in the database
  double resolve_s = 0.0;    ///< resolving the tunings
  double run_s = 0.0;        ///< running and writing
  long steps = 0;            ///< closed-loop samples simulated by this call
  int jobs = 0;              ///< worker threads used
};

/// Runs (or resumes) the campaign. Throws std::invalid_argument for bad options (naming the
/// option: --samples, --shard, --jobs) and std::runtime_error for a database of another
/// campaign or a tuning that cannot be resolved; runs already written stay written.
RunSummary run_campaign(const CampaignSpec& spec, const RunOptions& opt);

/// The refusals run_campaign makes before any run, without running: bad options
/// (std::invalid_argument) and an existing opt.out that is not a database of this campaign and
/// model (std::runtime_error naming it). A command line reports them as bad input.
void check_campaign_inputs(const CampaignSpec& spec, const RunOptions& opt);

/// The sizes, names and units of a model, as a database records them.
CampaignModel campaign_model(const model::Model& m);

/// The campaign table a run writes (and a resumed or merged database must agree with), the
/// base scenario's model among it.
std::map<std::string, std::string> campaign_meta(const CampaignSpec& spec, std::int64_t samples, const Shard& shard);

/// A resolved tuning as stored: the YAML text (17 significant digits) of control::tuning_to_yaml.
std::string tuning_yaml(const control::TuningSet& t);
control::TuningSet parse_tuning_yaml(const std::string& yaml, const std::string& where, const model::Model& m);
/// Computes one tuning of the campaign (analytical or PSO on spec.base, manual, file).
control::TuningSet resolve_tuning(const CampaignSpec& spec, const TuningSpec& t,
                                  const std::function<void(const std::string&)>& log = {});

/// One closed loop evaluated as the runner does it (cfg.plant is the run's plant; controllers
/// built for cfg's model). The row's run_key/tuning/sample/seed/factors/wall_us are left to the
/// caller. When traj is not null it receives the trajectory.
RunRow evaluate_run(const CampaignSpec& spec, const control::SystemConfig& cfg, control::Controllers& controllers,
                    std::vector<TrajectoryRow>* traj = nullptr, long* steps = nullptr);

}  // namespace tsmpc::campaign
