// The run database: one SQLite file per deployment holding every recorded run.
// Schema, writer and reader live together so the three cannot drift apart.
//
// Schema version 4 (PRAGMA user_version = 4, mirrored in meta('schema_version')):
//   runs(run_id PK, started_at, ended_at NULL, mode, scenario, config_json, complete)
//   plant_state(run_id, step, t, x, u_prev, ydes, x_true, d, recv_ns, src_ns)   PK(run_id, step)
//     (x: the state the plant published, i.e. measured; x_true: its true state; d: the disturbance)
//   membership(run_id, step, theta, mu, outside, recv_ns, src_ns)               PK(run_id, step)
//   local_control(run_id, step, region, controller_id, u, du,
//                 status, iterations, solve_us, recv_ns, src_ns)
//                                                        PK(run_id, step, region, controller_id)
//   command(run_id, step, u, regions_mask, degraded, recv_ns, src_ns)           PK(run_id, step)
//   controller_config(run_id, region, controller_id, method, nc, np, lambda_json,
//                     strength, received_step)
//   events(run_id, step, kind, source, text, region, from_controller, to_controller, strength,
//          recv_ns, src_ns)
//     (region..strength: controller_change's typed fields, NULL for the other kinds)
//   x, u_prev, ydes, x_true, d, theta, mu, u, du: TEXT, a JSON array of the run's model's size
//     (nx, nu, ny, nx, nu, np, nv, nu, nu), each number in shortest round-trip form, so the values
//     read back bit for bit and SQL reads them with json_extract(x, '$[0]') (the REAL columns t
//     and solve_us are SQLite's: a -0.0 there reads back as 0). Only finite values: the loop
//     refuses non-finite samples before recording them, a RunWriter any row holding one. Every
//     row of a run has the sizes of its first row of the table (x_true those of x, d those of
//     u_prev, du those of u).
//   regions_mask: bit j-1 set = region j answered (regions 1..64), the uint64's bit pattern.
//   recv_ns, src_ns: when the recorder received the sample (its clock) and when the writer wrote
//     it (DDS source timestamp), ns since the Unix epoch; NULL for rows of in-process tools.
// Older files: a RunWriter migrates them in place, one version at a time, in one transaction
// (1 -> 2 adds the events columns, NULL in the old rows; 2 -> 3 adds xt1..xt6 = x1..x6 and
// d1..d3 = 0 to the old rows, which a nominal plant wrote, and recv_ns/src_ns, NULL; 3 -> 4
// rebuilds plant_state, membership, local_control and command with the arrays, each old row
// read as a RunReader reads it (x = [x1..x6], theta = [theta1, theta2], mu = [mu1..mu4],
// u = [u1..u3], a NULL value as 0) and written as a RunWriter writes it, so exactly).
// A RunReader reads them without writing, as their migration would fill them.
// Times are ISO 8601 UTC strings; the row structs below carry everything but run_id,
// which the writer takes from the run opened by begin_run().
#pragma once

#include <array>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <variant>
#include <vector>

struct sqlite3;

namespace tsmpc::recording {

inline constexpr int kSchemaVersion = 4;

struct RunInfo {
  std::string run_id;
  std::string started_at;  // ISO 8601 UTC; begin_run() fills it with now() when empty
  std::optional<std::string> ended_at;
  std::string mode;
  std::string scenario;
  std::string config_json;
  bool complete = false;  // set by end_run(); false means the recorder stopped early
};

// A recorded sample's times, ns since the Unix epoch: recv_ns = the recorder's clock when its
// DDS reader received the sample, src_ns = the writer's clock when it wrote it (source timestamp).
struct SampleTimes {
  std::int64_t recv_ns = 0;
  std::int64_t src_ns = 0;
  bool operator==(const SampleTimes&) const = default;
};

struct PlantStateRow {
  std::int64_t step = 0;
  double t = 0;
  std::vector<double> x;            // x(k) as published, i.e. measured (what the controllers read)
  std::vector<double> u_prev;       // u(k-1), the command applied
  std::vector<double> ydes;         // y_des(k)
  std::vector<double> x_true;       // the plant's true x(k)
  std::vector<double> disturbance;  // d(t_k) at the inputs
  std::optional<SampleTimes> times;     // recorded from DDS; nullopt for in-process rows
};

struct MembershipRow {
  std::int64_t step = 0;
  std::vector<double> theta;  // the premise values z(x(k)), np of them
  std::vector<double> mu;     // the regions' weights, nv of them
  bool outside = false;  // premise variables outside the modelled sector
  std::optional<SampleTimes> times;
};

struct LocalControlRow {
  std::int64_t step = 0;
  int region = 0;
  std::string controller_id;
  std::vector<double> u;
  std::vector<double> du;
  int status = 0;
  int iterations = 0;
  double solve_us = 0;
  std::optional<SampleTimes> times;
};

struct CommandRow {
  std::int64_t step = 0;
  std::vector<double> u;
  std::int64_t regions_mask = 0;  // bit j-1 = region j; the uint64 mask's bit pattern
  bool degraded = false;
  std::optional<SampleTimes> times;
};

struct ControllerConfigRow {
  int region = 0;
  std::string controller_id;
  std::string method;
  int nc = 0, np = 0;
  std::string lambda_json;
  int strength = 0;
  std::int64_t received_step = 0;
};

// controller_change: region's controller from the event's step on, and the one before.
struct ControllerChange {
  int region = 0;
  std::string from;  // "-" before the region's first controller
  std::string to;
  int strength = 0;
};

struct EventRow {
  std::int64_t step = 0;
  std::string kind;
  std::string source;
  std::string text;                       // for people; programs read the typed fields
  std::optional<ControllerChange> change;  // kind "controller_change"
  std::optional<SampleTimes> times;        // nullopt also for the recorder's own events
};

// Thrown (by writer and reader) when a file's schema version is neither kSchemaVersion nor one
// they migrate (writer) or read (reader): 1, 2 and 3.
class SchemaVersionError : public std::runtime_error {
 public:
  SchemaVersionError(const std::filesystem::path& file, int found);
  int found() const noexcept { return found_; }
  int expected() const noexcept { return kSchemaVersion; }

 private:
  int found_;
};

// "run X is incomplete (recorder stopped before end_run)" — the one wording tools print.
std::string incomplete_run_warning(std::string_view run_id);

// Current UTC time as ISO 8601 with milliseconds, e.g. 2024-05-01T12:00:00.123Z.
std::string utc_now_iso8601();

struct WriterOptions {
  std::size_t batch_rows = 1000;                  // rows per transaction at most
  std::chrono::milliseconds max_latency{50};      // a queued row waits at most this long
  // A run is one transaction, committed by end_run() only if every row of it was stored, else
  // rolled back (also when the writer goes without end_run): a command that records a finished
  // result (tsmpc-analyze simulate) leaves the file as it was when it fails. Off for the
  // recorder, whose committed batches must survive the run's failure.
  bool one_transaction = false;
};

struct WriterStats {
  std::uint64_t rows_queued = 0;     // data rows accepted by push()
  std::uint64_t rows_committed = 0;  // data rows inside committed transactions
  std::uint64_t rows_failed = 0;     // rows SQLite rejected (e.g. duplicate key); see last_error
  std::uint64_t batches = 0;         // committed transactions
};

namespace detail {
struct DbCloser {
  void operator()(sqlite3* db) const noexcept;
};
using DbPtr = std::unique_ptr<sqlite3, DbCloser>;
struct EndRun {
  std::string ended_at;
};
using Item = std::variant<RunInfo, EndRun, PlantStateRow, MembershipRow, LocalControlRow,
                          CommandRow, ControllerConfigRow, EventRow>;
// The sizes of one run's arrays, each set by the run's first row holding it (sqlite_util.hpp).
struct RunShape {
  std::array<std::optional<std::size_t>, 7> sizes;
};
}  // namespace detail

// Writes runs from any number of producer threads. push() only enqueues under a mutex; a
// background thread owns the SQLite connection and commits batches. WAL + synchronous=NORMAL:
// a committed batch survives the process being killed (not necessarily a power cut).
class RunWriter {
 public:
  explicit RunWriter(const std::filesystem::path& file, WriterOptions options = {});
  ~RunWriter();  // flushes what is queued and joins; does NOT end_run (the run stays incomplete)
  RunWriter(const RunWriter&) = delete;
  RunWriter& operator=(const RunWriter&) = delete;

  // Opens a run; following rows belong to it. Throws std::logic_error if one is already open.
  void begin_run(RunInfo info);
  // Marks the open run complete with ended_at = now and waits for it to be committed.
  void end_run();

  // Enqueue only; throw std::logic_error when no run is open, std::invalid_argument naming the
  // file, table, column and step when a vector holds a non-finite value or its size differs from
  // the run's earlier rows of the table (see the schema above).
  void push(const PlantStateRow& row);
  void push(const MembershipRow& row);
  void push(const LocalControlRow& row);
  void push(const CommandRow& row);
  // The loop's rows moved in: their vectors are queued, not copied (the recorder's path).
  void push(PlantStateRow&& row);
  void push(MembershipRow&& row);
  void push(LocalControlRow&& row);
  void push(CommandRow&& row);
  void push(const ControllerConfigRow& row);
  void push(const EventRow& row);

  // Blocks until every row queued before the call has been written; returns the counters.
  WriterStats flush();
  WriterStats stats() const;
  std::string last_error() const;  // empty when nothing failed
  const std::filesystem::path& file() const noexcept { return file_; }

 private:
  void enqueue(detail::Item item, bool is_row);
  void run_loop();
  void write_batch(std::vector<detail::Item>& batch);
  void write_in_run_transaction(std::vector<detail::Item>& batch);  // one_transaction
  void roll_back_run(const std::string& why);

  std::filesystem::path file_;
  WriterOptions options_;
  detail::DbPtr db_;
  struct Statements;
  std::unique_ptr<Statements> stmts_;

  mutable std::mutex mu_;
  std::condition_variable work_cv_;
  std::condition_variable done_cv_;
  std::deque<detail::Item> queue_;
  std::uint64_t enqueued_ = 0;   // items (rows + run markers) ever queued
  std::uint64_t processed_ = 0;  // items taken off the queue and written (or failed)
  std::size_t flush_waiters_ = 0;
  bool stop_ = false;
  bool run_open_ = false;
  detail::RunShape shape_;  // of the open run
  WriterStats stats_;
  std::string last_error_;
  // one_transaction, the worker's: the open run's transaction, its rows so far, its first error.
  bool in_run_ = false;
  std::uint64_t run_rows_ = 0;
  std::string run_error_;
  std::thread worker_;  // last member: started after everything above exists
};

// Read-only view of a run database (SQLITE_OPEN_READONLY: the database and WAL files are never
// written; SQLite may still update the shared-memory index file *-shm of a WAL database).
class RunReader {
 public:
  // Throws std::runtime_error naming the file if it cannot be opened, SchemaVersionError when
  // its schema version is neither kSchemaVersion nor an older one it reads (1, 2, 3).
  explicit RunReader(const std::filesystem::path& file);
  ~RunReader();
  RunReader(RunReader&&) noexcept;
  RunReader& operator=(RunReader&&) noexcept;

  const std::filesystem::path& file() const noexcept { return file_; }
  // The file's version: kSchemaVersion, or 1, 2 or 3 (read as their migration would fill them;
  // a RunWriter migrates the file itself).
  int schema_version() const noexcept { return version_; }

  std::vector<RunInfo> runs() const;  // ordered by started_at, run_id
  bool empty() const;                 // no runs recorded
  std::optional<RunInfo> find_run(std::string_view run_id) const;
  std::vector<std::string> incomplete_runs() const;  // ids of runs with complete = 0

  // Each table of one run, ordered by step (then region, controller_id). Throw
  // std::runtime_error naming the file, table, column and step when an array is not a JSON array
  // of numbers or its size differs from the run's earlier rows of the table.
  std::vector<PlantStateRow> plant_state(std::string_view run_id) const;
  std::vector<MembershipRow> membership(std::string_view run_id) const;
  std::vector<LocalControlRow> local_control(std::string_view run_id) const;
  std::vector<CommandRow> commands(std::string_view run_id) const;
  std::vector<ControllerConfigRow> controller_configs(std::string_view run_id) const;
  std::vector<EventRow> events(std::string_view run_id) const;

  // Every table (all runs) as <dir>/<table>.csv with a header row (RFC 4180 quoting, doubles
  // in shortest round-trip form, arrays as their JSON text, NULL as an empty field), with the
  // current version's columns also for an older file (filled as its migration would; meta.csv
  // keeps the file's version).
  // Creates dir; returns the files.
  std::vector<std::filesystem::path> export_csv(const std::filesystem::path& dir) const;

 private:
  std::filesystem::path file_;
  detail::DbPtr db_;
  int version_ = kSchemaVersion;
};

}  // namespace tsmpc::recording
