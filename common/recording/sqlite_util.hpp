// Internal to tsmpc_recording: RAII wrappers over the SQLite C API and the schema itself.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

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
  Stmt& bind_null(int i);

  bool step();  // true while a row is available; throws on error
  void run();   // step to completion, then reset for reuse
  void reset() noexcept;

  double col_double(int c) const { return sqlite3_column_double(s_.get(), c); }
  std::int64_t col_int(int c) const { return sqlite3_column_int64(s_.get(), c); }
  std::string col_text(int c) const;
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

// Creates the schema on a fresh file, else checks the version (SchemaVersionError if foreign).
void ensure_schema(sqlite3* db, const std::filesystem::path& file);
// Checks the version of an existing file without writing to it.
// Returns the file's schema version; throws SchemaVersionError outside [min_version, kSchemaVersion].
int check_schema(sqlite3* db, const std::filesystem::path& file, int min_version = kSchemaVersion);

// The tables in dependency order, for export.
inline constexpr const char* kTables[] = {"meta",    "runs",    "plant_state",
                                          "membership", "local_control", "command",
                                          "controller_config", "events"};

}  // namespace tsmpc::recording::detail
