#pragma once
// Schema 1 of the campaign database, as common/campaign/campaign_db.cpp wrote it before databases
// were sized by the model: 3 channels with rt st ov se varu cse cee each, trajectories of 3 outputs
// and 3 inputs, no model keys, user_version 1. The tests write such databases with this SQL to
// hold the current code to reading, resuming and merging them.
#include <sqlite3.h>

#include <stdexcept>
#include <string>

namespace tsmpc::test {

inline void sqlite_exec(sqlite3* db, const std::string& sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string m = err ? err : "?";
    sqlite3_free(err);
    throw std::runtime_error(m + " in: " + sql);
  }
}

/// The columns of schema 1's `runs`, in its order (run_key first).
inline std::string schema1_run_columns() {
  std::string c = "run_key, tuning, sample, seed, factors_json, status, diverged, outside, saturated, not_settled, "
                  "failed, outside_steps, longest_saturation, steps";
  for (int ch = 1; ch <= 3; ++ch)
    for (const char* n : {"rt", "st", "ov", "se", "varu", "cse", "cee"}) c += std::string(", ") + n + std::to_string(ch);
  return c + ", max_abs_error, wall_us, error";
}

/// The tables and index of schema 1 and its user_version.
inline std::string schema1_sql() {
  std::string cols, traj;
  for (int ch = 1; ch <= 3; ++ch)
    for (const char* n : {"rt", "st", "ov", "se", "varu", "cse", "cee"}) cols += std::string(", ") + n + std::to_string(ch) + " REAL";
  for (const char* g : {"y", "ym", "ydes", "u", "d"})
    for (int i = 1; i <= 3; ++i) traj += std::string(", ") + g + std::to_string(i) + " REAL";
  return "CREATE TABLE campaign(key TEXT PRIMARY KEY, value TEXT);"
         "CREATE TABLE tunings(name TEXT PRIMARY KEY, method TEXT NOT NULL, tuning_yaml TEXT NOT NULL);"
         "CREATE TABLE runs(run_key TEXT PRIMARY KEY, tuning TEXT NOT NULL, sample INTEGER NOT NULL, seed INTEGER NOT NULL,"
         " factors_json TEXT NOT NULL, status TEXT NOT NULL, diverged INTEGER NOT NULL, outside INTEGER NOT NULL,"
         " saturated INTEGER NOT NULL, not_settled INTEGER NOT NULL, failed INTEGER NOT NULL, outside_steps INTEGER NOT NULL,"
         " longest_saturation INTEGER NOT NULL, steps INTEGER NOT NULL" +
         cols + ", max_abs_error REAL, wall_us REAL, error TEXT);" +
         "CREATE TABLE trajectories(run_key TEXT NOT NULL, step INTEGER NOT NULL, t REAL" + traj +
         ", PRIMARY KEY(run_key, step)) WITHOUT ROWID;"
         "CREATE INDEX runs_by_tuning ON runs(tuning, sample);"
         "PRAGMA user_version = 1;";
}

}  // namespace tsmpc::test
