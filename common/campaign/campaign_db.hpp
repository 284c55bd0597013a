#pragma once
// The campaign database: one SQLite file per Monte Carlo campaign (tsmpc-campaign run), written
// by the runner, read by `tsmpc-analyze campaign`, merged from shards by `tsmpc-analyze merge`.
// Its per-output and per-input columns are sized by the base scenario's model: ny outputs
// (i = 1..ny) and nu inputs (j = 1..nu).
//
// Schema (PRAGMA user_version = kCampaignSchemaVersion, mirrored in campaign('schema_version')):
//   campaign(key TEXT PRIMARY KEY, value TEXT)
//     keys: schema_version, file (path as given), file_text (the campaign YAML), file_hash
//     (SHA-256 hex of file_text), base_scenario (the base system YAML's path), base_text (its text),
//     samples, sampling ("lhs" | "grid"), seed, created_at (UTC, ISO 8601), name (the campaign's
//     name), shard ("i/N" as run, 1-based; "merged" in a merge's output), and the model the
//     columns follow: model (its name), ny, nu, outputs and inputs (JSON lists of {"name", "unit"}
//     in the model's order), model_sha256 and model_text (the model file as the campaign ran it)
//   tunings(name TEXT PRIMARY KEY, method TEXT, tuning_yaml TEXT)    the resolved tunings
//   runs(run_key TEXT PRIMARY KEY,            "<tuning>/<sample>"
//        tuning TEXT, sample INTEGER, seed INTEGER (63 bits, >= 0), factors_json TEXT,   {"plant.scale.Ixx": 1.21, ...}
//        status TEXT,                          "ok" | "diverged" | "error"
//        diverged INTEGER, outside INTEGER, saturated INTEGER, not_settled INTEGER, failed INTEGER,
//        outside_steps INTEGER, longest_saturation INTEGER, steps INTEGER,
//        rt<i>, st<i>, ov<i>, se<i> REAL for each output i, varu<j>, cse<j>, cee<j> REAL for each
//        input j (NULL where undefined), max_abs_error REAL (max_k max_i |y_i - y_des_i| after the
//        last reference change + settle window), wall_us REAL, error TEXT)
//   trajectories(run_key, step, t, y1..y<ny> (true), ym1..ym<ny> (measured), ydes1..ydes<ny>,
//        u1..u<nu>, d1..d<nu>, PRIMARY KEY(run_key, step)) WITHOUT ROWID   only with --trajectories
// Schema 1 is the 3-output, 3-input case of these columns without the model keys: it was written
// for the quad-tilt-wing only, and is read (and resumed, and merged) as schema1_model().
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tsmpc::campaign {

// An index a run does not have (it failed, or the index is undefined for it).
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

inline constexpr int kCampaignSchemaVersion = 2;

/// An output or an input of the model, as the report labels it.
struct Channel {
  std::string name, unit;
  bool operator==(const Channel&) const = default;
};

/// What a database's columns are sized and labelled by: the base scenario's model.
struct CampaignModel {
  std::string name;              ///< model::Model::name()
  std::vector<Channel> outputs;  ///< ny, in the model's order
  std::vector<Channel> inputs;   ///< nu
  int ny() const { return static_cast<int>(outputs.size()); }
  int nu() const { return static_cast<int>(inputs.size()); }
  /// "model 'qtw' (3 outputs, 3 inputs)".
  std::string describe() const;
  bool operator==(const CampaignModel&) const = default;
};
/// The model of a schema-1 database: the quad-tilt-wing (phi, theta, psi in rad; tau_phi,
/// tau_theta, tau_psi in N m), the only model schema 1 was written for.
CampaignModel schema1_model();
/// The campaign-table keys of m (model, ny, nu, outputs, inputs).
void put_model(std::map<std::string, std::string>& meta, const CampaignModel& m);
/// The model a campaign table records; throws std::runtime_error naming `where` and the key
/// when a key is missing or malformed, or when a size is outside model/limits.hpp.
CampaignModel model_from_meta(const std::map<std::string, std::string>& meta, const std::string& where);

/// Step indexes of one output over the segment after the last reference change (NaN = undefined,
/// stored as NULL).
struct OutputIndexes {
  double rt = kNaN, st = kNaN, ov = kNaN, se = kNaN;
};
/// Control indexes of one input over the run.
struct InputIndexes {
  double varu = kNaN, cse = kNaN, cee = kNaN;
};

/// One closed loop of a campaign.
struct RunRow {
  std::string run_key;                  ///< "<tuning>/<sample>"
  std::string tuning;                   ///< tuning name from the campaign file
  std::int64_t sample = 0;              ///< sample index 0..N-1 (the same factors for every tuning)
  std::uint64_t seed = 0;               ///< the run's seed (gusts and sensors are seeded from it)
  std::map<std::string, double> factors;  ///< factor name -> value
  std::string status = "ok";            ///< "ok" | "diverged" | "error"
  bool diverged = false;                ///< integration failed, non-finite, or |y - y_des| beyond the limit
  bool outside = false;                 ///< a premise left the T-S sector at some step
  bool saturated = false;               ///< a command sat on an input bound longer than the limit
  bool not_settled = false;             ///< some output not inside its 2 % band at the end
  bool failed = false;                  ///< any of the four above
  std::int64_t outside_steps = 0;
  std::int64_t longest_saturation = 0;  ///< samples, longest run of a command on a bound
  std::int64_t steps = 0;               ///< samples simulated
  std::vector<OutputIndexes> outputs;   ///< one per output of the model, on the true outputs
  std::vector<InputIndexes> inputs;     ///< one per input
  double max_abs_error = 0;             ///< see the schema comment
  double wall_us = 0;                   ///< wall time of the run
  std::string error;                    ///< the exception text for status "error"/"diverged"
};

/// One sample of a stored trajectory.
struct TrajectoryRow {
  std::int64_t step = 0;
  double t = 0;
  std::vector<double> y, y_meas, y_des;  ///< ny each
  std::vector<double> u, d;              ///< nu each
};

struct CampaignInfo {
  std::map<std::string, std::string> meta;           ///< the campaign table
  CampaignModel model;                               ///< what the columns follow
  std::map<std::string, std::string> tunings_yaml;   ///< tunings: name -> tuning YAML
  std::map<std::string, std::string> tunings_method; ///< tunings: name -> method
};

/// Read access (SQLITE_OPEN_READONLY). Throws std::runtime_error naming the file when it cannot be
/// opened or is not a campaign database of schema 1 or kCampaignSchemaVersion.
class CampaignReader {
 public:
  explicit CampaignReader(const std::filesystem::path& file);
  ~CampaignReader();
  CampaignReader(CampaignReader&&) noexcept;
  CampaignReader& operator=(CampaignReader&&) noexcept;

  const std::filesystem::path& file() const noexcept { return file_; }
  const CampaignModel& model() const;
  CampaignInfo info() const;
  std::vector<RunRow> runs() const;  ///< ordered by tuning, sample
  /// The stored trajectory of run_key (empty when the campaign kept none).
  std::vector<TrajectoryRow> trajectory(const std::string& run_key) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path file_;
};

/// The campaign-table keys that make two databases the same campaign: a resumed or merged
/// database must agree on them (file_hash covers the campaign file: seed, sampling, factors,
/// tunings; base_text the base scenario; samples may come from --samples).
inline const std::vector<std::string> kIdentityKeys{"file_hash", "base_text", "samples"};

/// Read-write access for the runner and merge, one writer thread. WAL with synchronous=NORMAL:
/// a committed transaction survives the process being killed (only a power loss may lose the
/// last ones), so a killed campaign keeps every run written.
class CampaignWriter {
 public:
  /// Opens `file`, creating it and the schema when it does not exist. `meta` must hold the model
  /// keys (put_model). On a new file `meta` is stored as the campaign table and sizes the columns;
  /// on an existing one the stored model must equal meta's (std::runtime_error naming the file
  /// and both models otherwise) and the stored table must agree with `meta` on kIdentityKeys
  /// (std::runtime_error naming the file and the key: "a campaign file whose hash differs is
  /// refused").
  CampaignWriter(const std::filesystem::path& file, const std::map<std::string, std::string>& meta);
  ~CampaignWriter();
  CampaignWriter(CampaignWriter&&) noexcept;
  CampaignWriter& operator=(CampaignWriter&&) noexcept;

  const std::filesystem::path& file() const noexcept { return file_; }
  std::map<std::string, std::string> meta() const;
  /// name -> {method, tuning_yaml}.
  std::map<std::string, std::pair<std::string, std::string>> tunings() const;
  /// Stores a resolved tuning; a name already stored with another method or YAML is an error.
  void put_tuning(const std::string& name, const std::string& method, const std::string& yaml);
  std::vector<std::string> run_keys() const;
  /// One transaction. trajectories is empty or has one entry per row (possibly empty).
  void write(const std::vector<RunRow>& rows, const std::vector<std::vector<TrajectoryRow>>& trajectories = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path file_;
};

struct MergeSummary {
  std::int64_t inputs = 0;        ///< databases read
  std::int64_t runs_added = 0;    ///< rows new to the output
  std::int64_t runs_same = 0;     ///< rows the output had already, with the same values
  std::int64_t trajectory_rows = 0;  ///< trajectory samples added
};

/// Merges campaign databases (the shards of one campaign, or partial runs of it) into `output`,
/// in one transaction: the output is unchanged when anything is refused. The output may exist
/// (a campaign database of the same campaign) or is created with the first input's campaign
/// table (its `shard` set to "merged"). Refused, naming the files: inputs of different models
/// (naming both), of different campaigns (kIdentityKeys), a tuning stored with different YAML, a run_key present twice with different
/// values (every column but wall_us compared). A new output is removed on failure.
MergeSummary merge(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& output);

}  // namespace tsmpc::campaign
