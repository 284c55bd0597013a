#pragma once
// Recorded-run analysis: the paper's performance indexes (tuning-and-metrics.md section 3) per
// output channel, the loop's health, and the completeness of a run, computed from a run database
// (common/recording) so in-process and distributed runs are analysed by the same code.
//
//   record_closed_loop  writes an in-process ClosedLoopResult into the recorder's schema
//   analyze_run         RunReader + run id -> RunReport (indexes, health, completeness, series)
//   compare_runs        several RunReports -> one table with the better value per row marked
//   write_*             Markdown (any ostream), CSV and JSON files
//   plot_*              PNG files drawn by gnuplot (a data file + a script, `gnuplot script`)
#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/closed_loop.hpp"
#include "control/config.hpp"
#include "metrics/indexes.hpp"
#include "recording/run_db.hpp"

namespace tsmpc::analysis {

/// Nothing could be analysed (unknown run, no samples, ...): the message says why.
class AnalysisError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A run is analysed with the sizes of the model it flew (model_of_run): its ny outputs and nu
// inputs, channel i pairing output i with input u_i (max(ny, nu) channels, the model's order),
// and its V regions 1..V.
/// A command within this distance (in its input's unit) of u_min or u_max sits on the bound (the
/// QP's active bounds are met to ~1e-10 relative; blending equal commands moves them by ulps).
inline constexpr double kSaturationTolerance = 1e-9;

// ---------------------------------------------------------------------------------------------
// Recording an in-process run.

struct RecordOptions {
  std::string mode = "in-process";  ///< runs.mode
  std::string started_at;           ///< empty: now
  bool end_run = true;              ///< false leaves the run incomplete (as a killed recorder)
  /// Swaps that were passed to run_closed_loop (ClosedLoopOptions::changes): each one adds a
  /// controller_config row and a controller_change event; its controller id is
  /// "<region's id>-s<step>" (region 1..V).
  std::vector<control::TuningChange> changes;
  /// Tuning the run started with; cfg.tuning when not set.
  std::optional<control::TuningSet> tuning;
};

/// The default controller ids: "<method>-r<region>", one per region of `tuning` (1..V).
std::vector<std::string> default_controller_ids(const control::TuningSet& tuning);

/// Writes `result` as run `run_id` into `writer`, in the schema the recorder uses:
///   runs         config_json = recording::RunConfig (the plant's RunInfo format) with
///                "system_yaml" = cfg.source_text, never truncated
///   plant_state  x(k) as the loop received it (measured), u_prev = the command of step k-1
///                (u_prev0 at k = 0), y_des(k), x_true(k), disturbance d(t_k)
///   membership   theta, mu, outside
///   local_control one row per region (1..V): u, du, status = int(qp::QpStatus), iterations, solve_us
///   command      u(k), regions_mask, degraded
///   controller_config one row per region (method, nc, np, lambda as a JSON array), plus swaps
///   events       start (step 0) and stop (step N, text = N) from source "in-process"
/// Every array has the model's size (any model: the recording is sized by it).
/// Then flushes, and calls end_run() unless options.end_run is false.
/// Throws std::invalid_argument unless controller_ids has one id per region of the model,
/// std::logic_error if a run is already open in `writer`, std::runtime_error if a row was
/// rejected (e.g. a duplicate run id).
void record_closed_loop(const control::ClosedLoopResult& result, const control::SystemConfig& cfg,
                        recording::RunWriter& writer, const std::string& run_id,
                        const std::vector<std::string>& controller_ids, const RecordOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Analysis.

/// An output or input of the run's model: its name and unit (model::Output, model::Input).
struct Signal {
  std::string name, unit;
};

/// The time series of one run (aligned with plant_state steps; NaN where a row is missing), one
/// vector per output (ny), input (nu) or region (V) of the run's model.
struct RunSeries {
  std::vector<Signal> outputs;  ///< the model's outputs, e.g. phi, theta, psi [rad]
  std::vector<Signal> inputs;   ///< the model's inputs, e.g. tau_phi, tau_theta, tau_psi [N m]
  std::vector<std::int64_t> step;
  std::vector<double> t;
  std::vector<std::vector<double>> y;            ///< true outputs: the model's outputs of x_true (indexes use them)
  std::vector<std::vector<double>> y_meas;       ///< measured outputs: of x (what the controllers read)
  std::vector<std::vector<double>> disturbance;  ///< d_i at t_k, per input, in the input's unit
  std::vector<std::vector<double>> ydes;         ///< references, per output
  std::vector<std::vector<double>> u;            ///< blended command u(k) (command table), per input
  std::vector<std::vector<double>> mu;           ///< memberships, per region
  /// local[j][i]: region j+1's command on input i (the row of the controller that answered;
  /// with several controllers per region, the last one in controller_id order).
  std::vector<std::vector<std::vector<double>>> local;
  std::vector<std::vector<double>> solve_us;           ///< every solve time of region j+1
  std::optional<std::vector<double>> u_min, u_max;     ///< input bounds from the config
};

/// Indexes of one channel (output i with input u_i). NaN where an index is undefined (no rise,
/// no settling, no step, no samples, no output or no input of that number) with the reason in
/// `note`.
struct ChannelIndexes {
  std::string output;  ///< the model's output name, e.g. "phi"; empty when i >= ny
  std::string input;   ///< "u1", "u2", ...; empty when i >= nu
  double y0 = 0, r = 0;
  double rt = 0, st = 0, ov = 0, se = 0;
  bool rose = false, settled = false;
  double sdi = 0;  ///< the run's SDI (the same for every channel); NaN when unavailable
  double varu = 0, cse = 0, cee = 0;
  /// The blended command u_i(k) on its input bound (metrics::saturation with kSaturationTolerance
  /// and the configuration's u_min/u_max, over the command rows in step order); nullopt when the
  /// configuration (so the bounds) is unavailable or no command was recorded.
  std::optional<metrics::Saturation> saturation;
  std::string note;
};

/// One step of one output's reference: where the reference of output `output` changes (or, at
/// sample 0, differs from the output), to the sample before the next step of any output or the
/// record's end.
/// The step indexes are metrics::step_indexes on that segment, times from the step.
struct ReferenceStep {
  std::size_t output = 0;  ///< 0-based
  std::int64_t k = 0;      ///< the sample the new reference first applies at
  double t = 0;            ///< its time
  std::int64_t samples = 0;  ///< the segment's length
  double y0 = 0, r = 0;    ///< the output at the step, the reference after it
  double rt = 0, st = 0, ov = 0;  ///< NaN when undefined (see note)
  double se = 0;           ///< |r - y| at the segment's last sample
  bool rose = false, settled = false;
  /// max |y_j - ydes_j| over the other outputs j in the segment: the step's interaction with
  /// them; NaN when another output's reference steps at the same sample.
  double interaction = 0;
  std::string note;
};

struct RegionHealth {
  int region = 1;
  metrics::Summary solve_us{0, 0, 0, 0, 0};  ///< n = 0 when the region never answered
  std::map<std::string, std::int64_t> status_counts;  ///< qp::to_string(status) -> rows
  std::int64_t not_solved = 0;                        ///< rows whose status is not Solved
  std::vector<std::string> controller_ids;            ///< distinct ids seen in local_control
  double spectral_radius = 0;  ///< rho(A - B K_mpc) of the controller used for SDI; NaN if none
  std::string sdi_controller;  ///< controller_config row the radius was computed from
};

struct TableCount {
  std::string table;
  std::int64_t rows = 0;
  std::int64_t expected = 0;  ///< from the plant_state steps (local_control: V per step)
  bool ok() const { return rows >= expected; }
};

/// A step k whose applied input u(k) (plant_state(k+1).u_prev) is not what the recording says.
struct ActuationMismatch {
  std::int64_t step = 0;                               ///< k
  std::vector<double> applied;                         ///< what the plant reports it applied
  std::optional<std::vector<double>> recorded;         ///< command(k), when recorded
  std::string why;
};
/// The u(k) the plant reports in plant_state(k+1) against the recorded command(k), or a documented
/// hold (a deadline_miss event of the plant at step k, and the held u is a recorded command of an
/// earlier step or the u applied before). Exact comparison: the plant reports what it applied.
struct ActuationCheck {
  std::int64_t checked = 0;  ///< steps compared (every plant_state but the first)
  std::int64_t holds = 0;    ///< of those, documented holds
  std::vector<ActuationMismatch> mismatches;
  bool ok() const { return mismatches.empty(); }
};
ActuationCheck check_actuation(const recording::RunReader& reader, const std::string& run_id);

struct RunReport {
  std::filesystem::path file;
  recording::RunInfo info;
  std::int64_t steps = 0;  ///< plant_state rows
  double Ts = 0;           ///< from the config, else from the sample times
  std::string model;  ///< the name of the model the run flew (model_of_run)
  std::vector<ChannelIndexes> channels;  ///< max(ny, nu) of them; an output's step indexes are its first reference step's
  std::vector<ReferenceStep> reference_steps;  ///< every output's, in time order (then output order)

  bool sdi_available = false;
  std::string sdi_note;  ///< why SDI is unavailable, or how it was computed
  double sdi = 0;        ///< NaN when unavailable

  /// Stability certificate of the blended loop (tuning/certify.hpp) for the same tunings as SDI:
  /// the most conservative LMI condition that holds at decay rate 1, or a growing membership
  /// sequence, or "not certified (the conditions are only sufficient)". No decay-rate bisection
  /// here (tsmpc-tune certify gives it).
  bool certificate_available = false;
  bool certified = false;
  std::string certificate;  ///< the verdict, or why it is unavailable

  /// max_k |y_meas - y| per output: the sensor error on the outputs; 0 for an ideal sensor.
  std::vector<double> sensor_error_max;
  /// max_k |d_i(t_k)| per input; 0 when no disturbance acts.
  std::vector<double> disturbance_max;

  std::vector<RegionHealth> regions;  ///< 1..V
  std::int64_t degraded_steps = 0;   ///< command rows with degraded = 1
  std::int64_t outside_steps = 0;    ///< membership rows with outside = 1
  std::int64_t deadline_misses = 0;  ///< events of kind "deadline_miss"
  std::int64_t controller_changes = 0;  ///< events of kind "controller_change"
  std::map<std::string, std::int64_t> event_counts;  ///< every kind

  std::vector<TableCount> completeness;  ///< membership, local_control, command, events(start/stop)
  bool complete = false;  ///< runs.complete and every table has its rows
  ActuationCheck actuation;  ///< applied inputs against the recorded commands
  std::vector<std::string> warnings;  ///< e.g. recording::incomplete_run_warning(run_id)

  RunSeries series;
};

/// Analyses run `run_id` (empty: the last run by started_at) with the sizes of its model. Throws
/// AnalysisError when the database holds no runs, the run is unknown (the message lists the ids),
/// has no plant_state rows, its model cannot be known, or a row's array is not of the model's
/// size (naming table, column, step and both sizes). An incomplete run is analysed and flagged
/// (complete = false, warnings).
RunReport analyze_run(const recording::RunReader& reader, const std::string& run_id = {});

/// The spectral radius rho(A - B K_mpc) of one region's unconstrained closed loop (eq. 13-14).
double closed_loop_spectral_radius(const control::SystemConfig& cfg, const control::RegionTuning& tuning);

/// Parses a run's config_json: the plant's JSON with "system_yaml" (and "system_file" for the
/// base directory of relative paths), or a bare SystemConfig YAML text. nullopt + `why` if not.
std::optional<control::SystemConfig> config_of_run(const recording::RunInfo& info, std::string* why = nullptr);
/// The model run `info` flew: `cfg`'s (its configuration, when available), else the model text
/// the run recorded, else the built-in quad-tilt-wing for runs recorded before models were
/// (no "model_yaml" nor "model_name" other than qtw). Throws AnalysisError when neither is known.
std::shared_ptr<const model::Model> model_of_run(const recording::RunInfo& info,
                                                 const std::optional<control::SystemConfig>& cfg);

// ---------------------------------------------------------------------------------------------
// Comparison.

/// Index names in table order and the rule: lower is better except for SDI (higher is better).
inline const std::array<const char*, 8> kIndexNames{"RT", "ST", "OV", "SE", "SDI", "VARU", "CSE", "CEE"};
bool lower_is_better(const std::string& index);
/// Values this close count as equal when marking the better one (numerical noise such as a
/// static error of 1e-14 vs 1e-13 rad is not a difference): |a - b| <= 1e-9 max(1, |a|, |b|).
inline constexpr double kTieTolerance = 1e-9;
bool same_value(double a, double b);
double index_value(const ChannelIndexes& c, const std::string& index);

struct CompareRow {
  std::string channel;  ///< "phi/u1"
  std::string index;    ///< one of kIndexNames
  std::vector<double> values;  ///< one per run
  std::vector<bool> best;      ///< marked runs: the best finite value (every tie, see same_value);
                               ///< none when every run is tied (or undefined)
};

struct Comparison {
  std::vector<std::string> labels;  ///< one per run: "<file stem>:<run id>"
  std::vector<CompareRow> rows;     ///< channel-major, kIndexNames order
};

Comparison compare_runs(const std::vector<RunReport>& reports);

// ---------------------------------------------------------------------------------------------
// Writers. Numbers are printed with 6 significant digits in Markdown, full precision in CSV/JSON;
// NaN is "n/a" in Markdown, empty in CSV and null in JSON.

void write_markdown(std::ostream& out, const RunReport& report);
void write_markdown(std::ostream& out, const Comparison& cmp, const std::vector<RunReport>& reports);
/// channel,output,input,y0,r,RT,ST,OV,SE,SDI,VARU,CSE,CEE,rose,settled,sat_samples,sat_longest,
/// sat_beyond,note (the saturation fields empty when unknown)
void write_indexes_csv(const std::filesystem::path& file, const RunReport& report);
/// region,n,median_us,p99_us,max_us,mean_us,not_solved,<status counts...>,spectral_radius
void write_health_csv(const std::filesystem::path& file, const RunReport& report);
/// channel,index,<label 1>,<label 1>_best,...
void write_compare_csv(const std::filesystem::path& file, const Comparison& cmp);
void write_json(const std::filesystem::path& file, const RunReport& report);
void write_compare_json(const std::filesystem::path& file, const Comparison& cmp);

// ---------------------------------------------------------------------------------------------
// Plots (gnuplot, pngcairo terminal when available, else png). Each throws std::runtime_error
// with gnuplot's message when gnuplot is missing or fails.

struct PlotOptions {
  int width = 1000, height = 750;  ///< pixels of every PNG
  std::string gnuplot = "gnuplot";  ///< program (searched in PATH)
};

/// The report's plots, written into `dir`: outputs.png (Fig. 3: true outputs, the measured ones
/// as points where they differ, references), controls.png (Fig. 4), memberships.png,
/// local_vs_blended.png, solve_times.png, and disturbance.png when some d_i(t_k) != 0 (else a
/// disturbance.png of an earlier report in `dir` is removed). Returns the files written.
std::vector<std::filesystem::path> plot_report(const RunReport& report, const std::filesystem::path& dir,
                                               const PlotOptions& options = {});
/// Overlays: compare_outputs.png, compare_controls.png.
std::vector<std::filesystem::path> plot_compare(const std::vector<RunReport>& reports,
                                                const std::vector<std::string>& labels,
                                                const std::filesystem::path& dir, const PlotOptions& options = {});

/// Throws std::invalid_argument when `output` is (or is the -wal/-shm/-journal of) one of the
/// input databases, so an analysis never writes over what it reads.
void ensure_not_input(const std::filesystem::path& output, const std::vector<std::filesystem::path>& inputs);

}  // namespace tsmpc::analysis
