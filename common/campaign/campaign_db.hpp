#pragma once
// The campaign database: one SQLite file per Monte Carlo campaign (tsmpc-campaign run), written
// by the runner, read by `tsmpc-analyze campaign`, merged from shards by `tsmpc-analyze merge`.
//
// Schema (PRAGMA user_version = kCampaignSchemaVersion, mirrored in campaign('schema_version')):
//   campaign(key TEXT PRIMARY KEY, value TEXT)
//     keys: schema_version, file (path as given), file_text (the campaign YAML), file_hash
//     (SHA-256 hex of file_text), base_scenario (the base system YAML's path), base_text (its text),
//     samples, sampling ("lhs" | "grid"), seed, created_at (UTC, ISO 8601), name (the campaign's
//     name), shard ("i/N" as run, 1-based; "merged" in a merge's output)
//   tunings(name TEXT PRIMARY KEY, method TEXT, tuning_yaml TEXT)    the resolved tunings
//   runs(run_key TEXT PRIMARY KEY,            "<tuning>/<sample>"
//        tuning TEXT, sample INTEGER, seed INTEGER (63 bits, >= 0), factors_json TEXT,   {"plant.scale.Ixx": 1.21, ...}
//        status TEXT,                          "ok" | "diverged" | "error"
//        diverged INTEGER, outside INTEGER, saturated INTEGER, not_settled INTEGER, failed INTEGER,
//        outside_steps INTEGER, longest_saturation INTEGER, steps INTEGER,
//        rt1, st1, ov1, se1, varu1, cse1, cee1, ... rt3 ... cee3 REAL (channel 1..3 = phi, theta, psi;
//        NULL where undefined), max_abs_error REAL (max_k max_i |y_i - y_des_i| after the last
//        reference change + settle window), wall_us REAL, error TEXT)
//   trajectories(run_key, step, t, y1, y2, y3 (true), ym1, ym2, ym3 (measured), ydes1..3, u1..u3,
//        d1..d3, PRIMARY KEY(run_key, step)) WITHOUT ROWID   only with --trajectories
#include <array>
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

inline constexpr int kCampaignSchemaVersion = 1;
inline constexpr int kChannels = 3;

/// Per-channel indexes of one closed loop, on the true outputs (NaN = undefined, stored as NULL).
struct ChannelResult {
  double rt = 0, st = 0, ov = 0, se = 0, varu = 0, cse = 0, cee = 0;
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
  std::array<ChannelResult, kChannels> channels{};
  double max_abs_error = 0;             ///< see the schema comment
  double wall_us = 0;                   ///< wall time of the run
  std::string error;                    ///< the exception text for status "error"/"diverged"
};

/// One sample of a stored trajectory.
struct TrajectoryRow {
  std::int64_t step = 0;
  double t = 0;
  std::array<double, 3> y{}, y_meas{}, y_des{}, u{}, d{};
};

struct CampaignInfo {
  std::map<std::string, std::string> meta;           ///< the campaign table
  std::map<std::string, std::string> tunings_yaml;   ///< tunings: name -> tuning YAML
  std::map<std::string, std::string> tunings_method; ///< tunings: name -> method
};

/// Read access (SQLITE_OPEN_READONLY). Throws std::runtime_error naming the file when it cannot be
/// opened or is not a campaign database of kCampaignSchemaVersion.
class CampaignReader {
 public:
  explicit CampaignReader(const std::filesystem::path& file);
  ~CampaignReader();
  CampaignReader(CampaignReader&&) noexcept;
  CampaignReader& operator=(CampaignReader&&) noexcept;

  const std::filesystem::path& file() const noexcept { return file_; }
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
  /// Opens `file`, creating it and the schema when it does not exist. On a new file `meta` is
  /// stored as the campaign table; on an existing one the stored table must agree with `meta` on
  /// kIdentityKeys (std::runtime_error naming the file and the key otherwise: "a campaign file
  /// whose hash differs is refused").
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
/// table (its `shard` set to "merged"). Refused, naming the files: inputs of different campaigns
/// (kIdentityKeys), a tuning stored with different YAML, a run_key present twice with different
/// values (every column but wall_us compared). A new output is removed on failure.
MergeSummary merge(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& output);

}  // namespace tsmpc::campaign
