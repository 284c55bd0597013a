// The schema (run_db.hpp), its migrations, and the SQLite helpers shared by writer and reader.
#include <ctime>
#include <string>

#include "recording/sqlite_util.hpp"

namespace tsmpc::recording {

namespace detail {

// WITHOUT ROWID: looked up by (run_id, step, ...) and stored in that order.
const char* const kLoopTablesSql = R"sql(
CREATE TABLE plant_state(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, t REAL NOT NULL,
  x TEXT NOT NULL, u_prev TEXT NOT NULL, ydes TEXT NOT NULL, x_true TEXT NOT NULL, d TEXT NOT NULL,
  recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE membership(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, theta TEXT NOT NULL, mu TEXT NOT NULL,
  outside INTEGER NOT NULL, recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE local_control(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, region INTEGER NOT NULL,
  controller_id TEXT NOT NULL, u TEXT NOT NULL, du TEXT NOT NULL,
  status INTEGER, iterations INTEGER, solve_us REAL, recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step, region, controller_id)) WITHOUT ROWID;
CREATE TABLE command(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, u TEXT NOT NULL,
  regions_mask INTEGER NOT NULL, degraded INTEGER NOT NULL, recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
)sql";

}  // namespace detail

namespace {

// The tables but the loop tables (kLoopTablesSql).
constexpr const char* kSchemaSql = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs(
  run_id TEXT PRIMARY KEY, started_at TEXT NOT NULL, ended_at TEXT NULL,
  mode TEXT NOT NULL, scenario TEXT NOT NULL, config_json TEXT NOT NULL,
  complete INTEGER NOT NULL DEFAULT 0);
CREATE TABLE controller_config(
  run_id TEXT NOT NULL, region INTEGER NOT NULL, controller_id TEXT NOT NULL,
  method TEXT, nc INTEGER, np INTEGER, lambda_json TEXT, strength INTEGER,
  received_step INTEGER);
CREATE INDEX controller_config_run ON controller_config(run_id, received_step);
CREATE TABLE events(
  run_id TEXT NOT NULL, step INTEGER, kind TEXT NOT NULL, source TEXT, text TEXT,
  region INTEGER, from_controller TEXT, to_controller TEXT, strength INTEGER,
  recv_ns INTEGER, src_ns INTEGER);
CREATE INDEX events_run ON events(run_id, step);
)sql";

// The oldest version a writer migrates (in place) and a reader reads.
constexpr int kOldestMigrated = 1;

std::string describe_mismatch(const std::filesystem::path& file, int found) {
  const std::string head = file.string() + ": run database schema version " + std::to_string(found);
  const std::string want = std::to_string(kSchemaVersion);
  if (found > kSchemaVersion)
    return head + " is newer than the supported version " + want + " (use a newer tsmpc build)";
  return head + " is older than the supported version " + want +
         (found == 0 ? " (not a tsmpc run database, or written before versioning)" : "");
}

}  // namespace

SchemaVersionError::SchemaVersionError(const std::filesystem::path& file, int found)
    : std::runtime_error(describe_mismatch(file, found)), found_(found) {}

std::string incomplete_run_warning(std::string_view run_id) {
  return "run " + std::string(run_id) + " is incomplete (recorder stopped before end_run)";
}

std::string utc_now_iso8601() {
  using namespace std::chrono;
  const auto now = system_clock::now();
  const std::time_t secs = system_clock::to_time_t(now);
  const auto ms = duration_cast<milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[40];
  const std::size_t n = std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  std::snprintf(buf + n, sizeof buf - n, ".%03dZ", static_cast<int>(ms));
  return buf;
}

namespace detail {

void DbCloser::operator()(sqlite3* db) const noexcept { sqlite3_close_v2(db); }

Stmt::Stmt(sqlite3* db, std::string_view sql) {
  sqlite3_stmt* raw = nullptr;
  const int rc = sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()),
                                    SQLITE_PREPARE_PERSISTENT, &raw, nullptr);
  s_.reset(raw);
  if (rc != SQLITE_OK)
    throw std::runtime_error("sqlite prepare failed: " + std::string(sqlite3_errmsg(db)) +
                             " in: " + std::string(sql));
}

void Stmt::check(int rc) const {
  if (rc != SQLITE_OK) throw std::runtime_error(sqlite3_errmsg(sqlite3_db_handle(s_.get())));
}

Stmt& Stmt::bind(int i, double v) {
  check(sqlite3_bind_double(s_.get(), i, v));
  return *this;
}
Stmt& Stmt::bind(int i, std::int64_t v) {
  check(sqlite3_bind_int64(s_.get(), i, v));
  return *this;
}
Stmt& Stmt::bind(int i, std::string_view v) {
  check(sqlite3_bind_text(s_.get(), i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  return *this;
}
Stmt& Stmt::bind_static(int i, std::string_view v) {
  check(sqlite3_bind_text(s_.get(), i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC));
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  check(sqlite3_bind_null(s_.get(), i));
  return *this;
}

bool Stmt::step() {
  const int rc = sqlite3_step(s_.get());
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  const std::string msg = sqlite3_errmsg(sqlite3_db_handle(s_.get()));
  sqlite3_reset(s_.get());
  throw std::runtime_error(msg);
}

void Stmt::run() {
  while (step()) {
  }
  reset();
}

void Stmt::reset() noexcept {
  sqlite3_reset(s_.get());
  sqlite3_clear_bindings(s_.get());
}

std::string_view Stmt::col_view(int c) const {
  const auto* p = sqlite3_column_text(s_.get(), c);
  return p ? std::string_view(reinterpret_cast<const char*>(p),
                              static_cast<std::size_t>(sqlite3_column_bytes(s_.get(), c)))
           : std::string_view();
}

std::string Stmt::col_text(int c) const {
  const auto* p = sqlite3_column_text(s_.get(), c);
  return p ? std::string(reinterpret_cast<const char*>(p),
                         static_cast<std::size_t>(sqlite3_column_bytes(s_.get(), c)))
           : std::string();
}

DbPtr open_db(const std::filesystem::path& file, int flags) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(file.c_str(), &raw, flags, nullptr);
  DbPtr db(raw);  // sqlite3_open_v2 may hand back a handle even on failure
  if (rc != SQLITE_OK)
    throw std::runtime_error("cannot open run database " + file.string() + ": " +
                             (raw ? sqlite3_errmsg(raw) : sqlite3_errstr(rc)));
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, 5000);  // a reader and the recorder may overlap
  return db;
}

void exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errmsg(db);
    sqlite3_free(err);
    throw std::runtime_error(msg);
  }
}

std::int64_t query_int(sqlite3* db, const char* sql) {
  Stmt s(db, sql);
  return s.step() ? s.col_int(0) : 0;
}

int check_schema(sqlite3* db, const std::filesystem::path& file, int min_version) {
  std::int64_t version = 0;
  try {
    version = query_int(db, "PRAGMA user_version");
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": not a readable SQLite database: " + e.what());
  }
  const auto has_table = [&](const char* name) {
    Stmt t(db, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?1");
    t.bind(1, std::string_view(name));
    return t.step();
  };
  if (!has_table("meta") && has_table("campaign"))
    throw std::runtime_error(file.string() + ": a campaign database (tsmpc-campaign), not a run database: read it "
                             "with `tsmpc-analyze campaign " + file.string() + "`");
  if (version < min_version || version > kSchemaVersion) throw SchemaVersionError(file, static_cast<int>(version));
  // meta must agree: a mismatch means someone edited one but not the other.
  Stmt meta(db, "SELECT value FROM meta WHERE key = 'schema_version'");
  if (!meta.step() || meta.col_text(0) != std::to_string(version))
    throw std::runtime_error(file.string() + ": meta.schema_version disagrees with user_version " +
                             std::to_string(version));
  return static_cast<int>(version);
}

namespace {

// 3 -> 4: the loop tables rebuilt with the arrays, each old row read as a RunReader reads a
// version 3 file and written as a RunWriter writes it: exactly (SQL's json_array would print
// the numbers with 15 digits).
void migrate_loop_tables(sqlite3* db, const std::filesystem::path& file) {
  constexpr const char* kTablesV3[] = {"plant_state", "membership", "local_control", "command"};
  for (const std::string t : kTablesV3) exec(db, ("ALTER TABLE " + t + " RENAME TO " + t + "_v3").c_str());
  exec(db, kLoopTablesSql);
  LoopInserts insert(db);
  const LoopSource v3{db, file, 3};
  for (const std::string t : kTablesV3) {
    const std::string old = t + "_v3";
    std::vector<std::string> runs;
    for (Stmt s(db, "SELECT DISTINCT run_id FROM " + old); s.step();) runs.push_back(s.col_text(0));
    for (const auto& run : runs) {
      if (t == "plant_state")
        for (const auto& r : read_plant_state(v3, run, old)) insert.insert(run, r);
      else if (t == "membership")
        for (const auto& r : read_membership(v3, run, old)) insert.insert(run, r);
      else if (t == "local_control")
        for (const auto& r : read_local_control(v3, run, old)) insert.insert(run, r);
      else
        for (const auto& r : read_commands(v3, run, old)) insert.insert(run, r);
    }
    exec(db, ("DROP TABLE " + old).c_str());
  }
  exec(db, "UPDATE meta SET value = '4' WHERE key = 'schema_version'; PRAGMA user_version = 4;");
}

}  // namespace

void ensure_schema(sqlite3* db, const std::filesystem::path& file) {
  // Refuse a foreign or other-version file before writing anything to it (not even the WAL switch).
  const auto found = query_int(db, "PRAGMA user_version");
  if (found != 0 && (found < kOldestMigrated || found > kSchemaVersion))
    throw SchemaVersionError(file, static_cast<int>(found));
  if (found == 0 && query_int(db, "SELECT count(*) FROM sqlite_schema") != 0)
    throw SchemaVersionError(file, 0);
  // BEGIN IMMEDIATE: two writers racing on a fresh file must not both create the schema.
  exec(db, "BEGIN IMMEDIATE");
  try {
    const auto version = query_int(db, "PRAGMA user_version");
    const auto objects = query_int(db, "SELECT count(*) FROM sqlite_schema");
    if (version == 0 && objects == 0) {
      exec(db, kSchemaSql);
      exec(db, kLoopTablesSql);
      exec(db, ("INSERT INTO meta(key, value) VALUES('schema_version', '" +
                std::to_string(kSchemaVersion) + "')").c_str());
      exec(db, ("PRAGMA user_version = " + std::to_string(kSchemaVersion)).c_str());
    } else if (version >= kOldestMigrated && version < kSchemaVersion) {
      // Each step migrates one version, so an old file goes 1 -> 2 -> 3 -> 4 in one transaction.
      // New columns come last: a migrated table has a fresh one's column order.
      if (version == 1) {
        // 1 -> 2: controller_change's typed fields, NULL in the rows written before.
        exec(db, "ALTER TABLE events ADD COLUMN region INTEGER;"
                 "ALTER TABLE events ADD COLUMN from_controller TEXT;"
                 "ALTER TABLE events ADD COLUMN to_controller TEXT;"
                 "ALTER TABLE events ADD COLUMN strength INTEGER;"
                 "UPDATE meta SET value = '2' WHERE key = 'schema_version';"
                 "PRAGMA user_version = 2;");
      }
      if (version <= 2) {
        // 2 -> 3: the plant's true state and disturbance, and the samples' times. The rows written
        // before came from the nominal plant, whose state is its true state and which no
        // disturbance acts on.
        exec(db, "ALTER TABLE plant_state ADD COLUMN xt1 REAL; ALTER TABLE plant_state ADD COLUMN xt2 REAL;"
                 "ALTER TABLE plant_state ADD COLUMN xt3 REAL; ALTER TABLE plant_state ADD COLUMN xt4 REAL;"
                 "ALTER TABLE plant_state ADD COLUMN xt5 REAL; ALTER TABLE plant_state ADD COLUMN xt6 REAL;"
                 "ALTER TABLE plant_state ADD COLUMN d1 REAL; ALTER TABLE plant_state ADD COLUMN d2 REAL;"
                 "ALTER TABLE plant_state ADD COLUMN d3 REAL;"
                 "UPDATE plant_state SET xt1 = x1, xt2 = x2, xt3 = x3, xt4 = x4, xt5 = x5, xt6 = x6,"
                 " d1 = 0.0, d2 = 0.0, d3 = 0.0;"
                 // The recorder's receive and source times: not kept before, NULL.
                 "ALTER TABLE plant_state ADD COLUMN recv_ns INTEGER; ALTER TABLE plant_state ADD COLUMN src_ns INTEGER;"
                 "ALTER TABLE membership ADD COLUMN recv_ns INTEGER; ALTER TABLE membership ADD COLUMN src_ns INTEGER;"
                 "ALTER TABLE local_control ADD COLUMN recv_ns INTEGER; ALTER TABLE local_control ADD COLUMN src_ns INTEGER;"
                 "ALTER TABLE command ADD COLUMN recv_ns INTEGER; ALTER TABLE command ADD COLUMN src_ns INTEGER;"
                 "ALTER TABLE events ADD COLUMN recv_ns INTEGER; ALTER TABLE events ADD COLUMN src_ns INTEGER;"
                 "UPDATE meta SET value = '3' WHERE key = 'schema_version';"
                 "PRAGMA user_version = 3;");
      }
      if (version <= 3) migrate_loop_tables(db, file);
    }
    exec(db, "COMMIT");
  } catch (...) {
    sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
  check_schema(db, file);
}

}  // namespace detail
}  // namespace tsmpc::recording
