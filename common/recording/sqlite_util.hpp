// Internal to tsmpc_recording: RAII wrappers over the SQLite C API and the schema itself.
#pragma once

#include <sqlite3.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "recording/run_db.hpp"

namespace tsmpc::recording::detail {

struct StmtFinalizer {
  void operator()(sqlite3_stmt* s) const noexcept { sqlite3_finalize(s); }
};

// A prepared statement; bind indexes are 1-based, column indexes 0-based as in SQLite.
class Stmt {
 public:
  Stmt() = default;
  Stmt(sqlite3* db, std::string_view sql);

  Stmt& bind(int i, double v);
  Stmt& bind(int i, std::int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind(int i, bool v) { return bind(i, static_cast<std::int64_t>(v ? 1 : 0)); }
  Stmt& bind(int i, std::string_view v);
  Stmt& bind_static(int i, std::string_view v);  // v stays valid and unchanged until the step
  Stmt& bind_null(int i);

  bool step();  // true while a row is available; throws on error
  void run();   // step to completion, then reset for reuse
  void reset() noexcept;

  double col_double(int c) const { return sqlite3_column_double(s_.get(), c); }
  std::int64_t col_int(int c) const { return sqlite3_column_int64(s_.get(), c); }
  std::string col_text(int c) const;
  std::string_view col_view(int c) const;  // valid until the next step or reset
  bool col_null(int c) const { return sqlite3_column_type(s_.get(), c) == SQLITE_NULL; }
  sqlite3_stmt* get() const noexcept { return s_.get(); }

 private:
  void check(int rc) const;
  std::unique_ptr<sqlite3_stmt, StmtFinalizer> s_;
};

// Opens or throws std::runtime_error naming the file.
DbPtr open_db(const std::filesystem::path& file, int flags);
void exec(sqlite3* db, const char* sql);
std::int64_t query_int(sqlite3* db, const char* sql);

// The current schema's loop tables (plant_state, membership, local_control, command).
extern const char* const kLoopTablesSql;

// Creates the schema on a fresh file, else checks the version (SchemaVersionError if foreign).
void ensure_schema(sqlite3* db, const std::filesystem::path& file);
// Checks the version of an existing file without writing to it.
// Returns the file's schema version; throws SchemaVersionError outside [min_version, kSchemaVersion].
int check_schema(sqlite3* db, const std::filesystem::path& file, int min_version = kSchemaVersion);

// The loop tables' arrays (run_db.hpp's schema): JSON arrays, numbers in shortest round-trip form.
// Appends [v0,v1,...] to `out`; the values are finite (check_row refuses the others).
void append_json_array(std::string& out, std::span<const double> v);
// Parses a JSON array of numbers (each within a double's range) into `out`; false for anything else.
bool parse_json_array(std::string_view text, std::vector<double>& out);

// Why `item` cannot be recorded in a run whose earlier rows have `shape` (a non-finite value, or
// an array of another size), naming table, column and step; nullopt when it can, and then
// `shape` holds the sizes the row set.
std::optional<std::string> check_row(RunShape& shape, const Item& item);

// The inserts of the four loop tables of the current schema (the writer's, and the migration's).
class LoopInserts {
 public:
  explicit LoopInserts(sqlite3* db);
  void insert(std::string_view run_id, const PlantStateRow& r);
  void insert(std::string_view run_id, const MembershipRow& r);
  void insert(std::string_view run_id, const LocalControlRow& r);
  void insert(std::string_view run_id, const CommandRow& r);

 private:
  // Binds v's text at parameter i (kFirstArray.. of a statement), SQLite reading it in place.
  void bind_array(Stmt& s, int i, std::span<const double> v);
  static constexpr int kFirstArray = 3;
  Stmt plant_, membership_, local_, command_;
  std::array<std::string, 6> text_;  // per parameter kFirstArray..8, reused row after row
};

// recv_ns, src_ns at column c; nullopt when NULL (in-process rows, files before version 3).
std::optional<SampleTimes> read_times(const Stmt& s, int c);
// The times' select list of a file of `version` (before 3 there are none).
std::string times_columns(int version);
// "p1, p2, ..., pn": the fixed columns of an array before version 4.
std::string numbered(std::string_view prefix, int n);

// One run's rows of the loop tables of a file of schema `version` (older ones read as their
// migration fills them), from `table` (another name while migrating). Throw std::runtime_error
// naming the file, table, column and step for an array that is not one or has another size.
struct LoopSource {
  sqlite3* db;
  const std::filesystem::path& file;
  int version;
};
std::vector<PlantStateRow> read_plant_state(const LoopSource& src, std::string_view run_id,
                                            std::string_view table = "plant_state");
std::vector<MembershipRow> read_membership(const LoopSource& src, std::string_view run_id,
                                           std::string_view table = "membership");
std::vector<LocalControlRow> read_local_control(const LoopSource& src, std::string_view run_id,
                                                std::string_view table = "local_control");
std::vector<CommandRow> read_commands(const LoopSource& src, std::string_view run_id,
                                      std::string_view table = "command");

// The tables in dependency order, for export.
inline constexpr const char* kTables[] = {"meta",    "runs",    "plant_state",
                                          "membership", "local_control", "command",
                                          "controller_config", "events"};

}  // namespace tsmpc::recording::detail
