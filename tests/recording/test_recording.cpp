#include <gtest/gtest.h>
#include <sqlite3.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "recording/run_db.hpp"

namespace fs = std::filesystem;
using namespace tsmpc::recording;

namespace {

// A fresh directory per test, removed afterwards.
class RecordingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("tsmpc_rec_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_ / "run.db", fs::perms::owner_read | fs::perms::owner_write, ec);
    fs::remove_all(dir_, ec);
  }
  fs::path db() const { return dir_ / "run.db"; }
  fs::path dir_;
};

RunInfo make_run(const std::string& id) {
  RunInfo r;
  r.run_id = id;
  r.started_at = "2024-01-01T00:00:00.000Z";
  r.mode = "sim";
  r.scenario = "step_roll";
  r.config_json = R"({"Ts":0.01,"note":"a, \"quoted\" value"})";
  return r;
}

PlantStateRow plant(std::int64_t k) {
  PlantStateRow r;
  r.step = k;
  r.t = 0.01 * static_cast<double>(k);
  for (int i = 0; i < 6; ++i) r.x[i] = 0.1 * i + 1e-3 * static_cast<double>(k) + 1.0 / 3.0;
  r.u_prev = {1.5, -2.25, 1e-9 * static_cast<double>(k)};
  r.ydes = {0.1, 0.2, 0.3};
  for (int i = 0; i < 6; ++i) r.x_true[i] = r.x[i] - 1e-4 * (i + 1);  // the measurement's error
  r.disturbance = {0.05, -0.025, 1e-6 * static_cast<double>(k)};
  return r;
}

// The version 2 schema as that version created it (the tables a version 2 recorder wrote).
constexpr const char* kVersion2Sql = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs(
  run_id TEXT PRIMARY KEY, started_at TEXT NOT NULL, ended_at TEXT NULL,
  mode TEXT NOT NULL, scenario TEXT NOT NULL, config_json TEXT NOT NULL,
  complete INTEGER NOT NULL DEFAULT 0);
CREATE TABLE plant_state(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, t REAL NOT NULL,
  x1 REAL, x2 REAL, x3 REAL, x4 REAL, x5 REAL, x6 REAL,
  u_prev1 REAL, u_prev2 REAL, u_prev3 REAL,
  ydes1 REAL, ydes2 REAL, ydes3 REAL,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE membership(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, theta1 REAL, theta2 REAL,
  mu1 REAL, mu2 REAL, mu3 REAL, mu4 REAL, outside INTEGER NOT NULL,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE local_control(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, region INTEGER NOT NULL,
  controller_id TEXT NOT NULL,
  u1 REAL, u2 REAL, u3 REAL, du1 REAL, du2 REAL, du3 REAL,
  status INTEGER, iterations INTEGER, solve_us REAL,
  PRIMARY KEY(run_id, step, region, controller_id)) WITHOUT ROWID;
CREATE TABLE command(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, u1 REAL, u2 REAL, u3 REAL,
  regions_mask INTEGER NOT NULL, degraded INTEGER NOT NULL,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE controller_config(
  run_id TEXT NOT NULL, region INTEGER NOT NULL, controller_id TEXT NOT NULL,
  method TEXT, nc INTEGER, np INTEGER, lambda_json TEXT, strength INTEGER,
  received_step INTEGER);
CREATE INDEX controller_config_run ON controller_config(run_id, received_step);
CREATE TABLE events(
  run_id TEXT NOT NULL, step INTEGER, kind TEXT NOT NULL, source TEXT, text TEXT,
  region INTEGER, from_controller TEXT, to_controller TEXT, strength INTEGER);
CREATE INDEX events_run ON events(run_id, step);
INSERT INTO meta VALUES('schema_version', '2');
INSERT INTO runs VALUES('v2run', '2024-01-01T00:00:00.000Z', '2024-01-01T00:00:01.000Z', 'lockstep', 'step_roll',
                        '{}', 1);
INSERT INTO plant_state VALUES('v2run', 0, 0.0, 0.25, -0.5, 0.125, 1.0, -2.0, 3.0, 0.5, 0.75, -0.125, 0.1, 0.2, 0.3);
INSERT INTO plant_state VALUES('v2run', 1, 0.01, 0.3, -0.4, 0.2, 1.5, -2.5, 3.5, 0.6, 0.7, -0.1, 0.1, 0.2, 0.3);
INSERT INTO events VALUES('v2run', 1, 'controller_change', 'blender', 'region 3: - -> c', 3, '-', 'c', 30);
PRAGMA user_version = 2;
)sql";

// What kVersion2Sql's plant_state rows are, with the values version 3 gives them.
std::vector<PlantStateRow> version2_rows() {
  std::vector<PlantStateRow> rows(2);
  rows[0] = {0, 0.0, {0.25, -0.5, 0.125, 1.0, -2.0, 3.0}, {0.5, 0.75, -0.125}, {0.1, 0.2, 0.3}, {}, {}};
  rows[1] = {1, 0.01, {0.3, -0.4, 0.2, 1.5, -2.5, 3.5}, {0.6, 0.7, -0.1}, {0.1, 0.2, 0.3}, {}, {}};
  for (auto& r : rows) r.x_true = r.x;  // disturbance stays 0
  return rows;
}

// The column names of a table, in order.
std::vector<std::string> columns(const fs::path& file, const char* table) {
  sqlite3* db = nullptr;
  std::vector<std::string> out;
  if (sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return out;
  sqlite3_stmt* s = nullptr;
  if (sqlite3_prepare_v2(db, (std::string("PRAGMA table_info(") + table + ")").c_str(), -1, &s, nullptr) == SQLITE_OK)
    while (sqlite3_step(s) == SQLITE_ROW) out.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(s, 1)));
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

void expect_rows(const std::vector<PlantStateRow>& got, const std::vector<PlantStateRow>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE("step " + std::to_string(want[k].step));
    EXPECT_EQ(got[k].step, want[k].step);
    EXPECT_EQ(got[k].t, want[k].t);
    EXPECT_EQ(got[k].x, want[k].x);
    EXPECT_EQ(got[k].u_prev, want[k].u_prev);
    EXPECT_EQ(got[k].ydes, want[k].ydes);
    EXPECT_EQ(got[k].x_true, want[k].x_true);
    EXPECT_EQ(got[k].disturbance, want[k].disturbance);
    EXPECT_EQ(got[k].times, want[k].times);
  }
}

// Raw sqlite for setting up foreign files in the tests.
void raw_exec(const fs::path& file, const char* sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  sqlite3_close(db);
}

// Kills and reaps a forked child if a failed assertion returns before the test did.
struct ChildGuard {
  pid_t pid;
  bool reaped = false;
  ~ChildGuard() {
    if (pid > 0 && !reaped) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_F(RecordingTest, RoundTripEveryTable) {
  MembershipRow m{7, 0.25, -0.5, {0.1, 0.2, 0.3, 0.4}, true};
  LocalControlRow lc1{7, 2, "mpc-b", {1, 2, 3}, {0.1, 0.2, 0.3}, 0, 12, 85.5};
  LocalControlRow lc0{7, 0, "mpc-a", {4, 5, 6}, {-0.1, -0.2, -0.3}, 3, 40, 120.25};
  CommandRow c{7, {0.5, 0.6, 0.7}, 0b1011, true};
  ControllerConfigRow cfg{1, "mpc-a", "analytical", 3, 20, "[1.0,2.0,3.0]", 2, 0};
  EventRow ev{9, "degraded", "fusion", "region 3 silent, text with\nnewline", {}};
  EventRow change{10, "controller_change", "blender", "region 2: a -> b", ControllerChange{2, "a", "b", 20}};
  {
    RunWriter w(db());
    w.begin_run(make_run("r1"));
    w.push(plant(1));
    w.push(plant(0));  // out of order on purpose: the reader orders by step
    w.push(m);
    w.push(lc1);
    w.push(lc0);
    w.push(c);
    w.push(cfg);
    w.push(ev);
    w.push(change);
    w.end_run();
    EXPECT_TRUE(w.last_error().empty()) << w.last_error();
  }
  RunReader r(db());
  EXPECT_EQ(r.schema_version(), kSchemaVersion);
  ASSERT_FALSE(r.empty());
  const auto runs = r.runs();
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].run_id, "r1");
  EXPECT_EQ(runs[0].started_at, "2024-01-01T00:00:00.000Z");
  EXPECT_EQ(runs[0].mode, "sim");
  EXPECT_EQ(runs[0].scenario, "step_roll");
  EXPECT_EQ(runs[0].config_json, make_run("r1").config_json);
  EXPECT_TRUE(runs[0].complete);
  ASSERT_TRUE(runs[0].ended_at.has_value());
  EXPECT_TRUE(r.incomplete_runs().empty());

  const auto ps = r.plant_state("r1");
  ASSERT_EQ(ps.size(), 2u);
  for (std::int64_t k = 0; k < 2; ++k) {
    const auto want = plant(k);
    EXPECT_EQ(ps[k].step, k);
    EXPECT_EQ(ps[k].t, want.t);
    EXPECT_EQ(ps[k].x, want.x);  // bit-exact: REAL is an IEEE double
    EXPECT_EQ(ps[k].u_prev, want.u_prev);
    EXPECT_EQ(ps[k].ydes, want.ydes);
    EXPECT_EQ(ps[k].x_true, want.x_true);
    EXPECT_EQ(ps[k].disturbance, want.disturbance);
    EXPECT_NE(ps[k].x_true, ps[k].x);  // stored apart, not copied from x
  }
  const auto ms = r.membership("r1");
  ASSERT_EQ(ms.size(), 1u);
  EXPECT_EQ(ms[0].step, 7);
  EXPECT_EQ(ms[0].theta1, 0.25);
  EXPECT_EQ(ms[0].theta2, -0.5);
  EXPECT_EQ(ms[0].mu, m.mu);
  EXPECT_TRUE(ms[0].outside);

  const auto lc = r.local_control("r1");
  ASSERT_EQ(lc.size(), 2u);
  EXPECT_EQ(lc[0].region, 0);  // ordered by region within the step
  EXPECT_EQ(lc[0].controller_id, "mpc-a");
  EXPECT_EQ(lc[0].u, lc0.u);
  EXPECT_EQ(lc[0].du, lc0.du);
  EXPECT_EQ(lc[0].status, 3);
  EXPECT_EQ(lc[0].iterations, 40);
  EXPECT_EQ(lc[0].solve_us, 120.25);
  EXPECT_EQ(lc[1].region, 2);
  EXPECT_EQ(lc[1].controller_id, "mpc-b");

  const auto cs = r.commands("r1");
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].u, c.u);
  EXPECT_EQ(cs[0].regions_mask, 0b1011);
  EXPECT_TRUE(cs[0].degraded);

  const auto cf = r.controller_configs("r1");
  ASSERT_EQ(cf.size(), 1u);
  EXPECT_EQ(cf[0].region, 1);
  EXPECT_EQ(cf[0].controller_id, "mpc-a");
  EXPECT_EQ(cf[0].method, "analytical");
  EXPECT_EQ(cf[0].nc, 3);
  EXPECT_EQ(cf[0].np, 20);
  EXPECT_EQ(cf[0].lambda_json, "[1.0,2.0,3.0]");
  EXPECT_EQ(cf[0].strength, 2);

  const auto es = r.events("r1");
  ASSERT_EQ(es.size(), 2u);
  EXPECT_EQ(es[0].step, 9);
  EXPECT_EQ(es[0].kind, "degraded");
  EXPECT_EQ(es[0].source, "fusion");
  EXPECT_EQ(es[0].text, ev.text);
  EXPECT_FALSE(es[0].change.has_value());
  ASSERT_TRUE(es[1].change.has_value());
  EXPECT_EQ(es[1].change->region, 2);
  EXPECT_EQ(es[1].change->from, "a");
  EXPECT_EQ(es[1].change->to, "b");
  EXPECT_EQ(es[1].change->strength, 20);

  EXPECT_TRUE(r.plant_state("nope").empty());
  EXPECT_FALSE(r.find_run("nope").has_value());
}

TEST_F(RecordingTest, ExportCsvHasHeaderAndQuoting) {
  {
    RunWriter w(db());
    w.begin_run(make_run("r1"));
    w.push(plant(0));
    w.push(EventRow{0, "note", "test", "a,b \"c\""});
    w.end_run();
  }
  RunReader r(db());
  const auto files = r.export_csv(dir_ / "csv");
  ASSERT_EQ(files.size(), 8u);
  for (const auto& f : files) EXPECT_TRUE(fs::exists(f)) << f;
  const auto ps = slurp(dir_ / "csv" / "plant_state.csv");
  EXPECT_EQ(ps.rfind("run_id,step,t,x1,x2,x3,x4,x5,x6,u_prev1,u_prev2,u_prev3,ydes1,ydes2,ydes3,"
                     "xt1,xt2,xt3,xt4,xt5,xt6,d1,d2,d3,recv_ns,src_ns\r\n",
                     0),
            0u)
      << ps;
  EXPECT_NE(ps.find("r1,0,0,0.3333333333333333,"), std::string::npos) << ps;
  // After ydes: xt1 (1/3 - 1e-4, shortest round-trip form) ... and the disturbance of step 0.
  EXPECT_NE(ps.find(",0.1,0.2,0.3,0.3332333333333333,"), std::string::npos) << ps;
  EXPECT_NE(ps.find(",0.05,-0.025,0,,\r\n"), std::string::npos) << ps;  // no sample times: NULL
  const auto ev = slurp(dir_ / "csv" / "events.csv");
  EXPECT_NE(ev.find("\"a,b \"\"c\"\"\""), std::string::npos) << ev;
  const auto meta = slurp(dir_ / "csv" / "meta.csv");
  EXPECT_NE(meta.find("schema_version," + std::to_string(kSchemaVersion)), std::string::npos) << meta;
}

TEST_F(RecordingTest, BatchingCountersAndOneFlush) {
  constexpr int kRows = 20000;
  WriterOptions opt;
  opt.batch_rows = 500;
  opt.max_latency = std::chrono::milliseconds(50);
  RunWriter w(db(), opt);
  w.begin_run(make_run("big"));
  for (int k = 0; k < kRows; ++k) w.push(plant(k));
  const auto st = w.flush();
  EXPECT_EQ(st.rows_queued, static_cast<std::uint64_t>(kRows));
  EXPECT_EQ(st.rows_committed, static_cast<std::uint64_t>(kRows));
  EXPECT_EQ(st.rows_failed, 0u);
  // Batches hold at most batch_rows items, and rows really were grouped.
  EXPECT_GE(st.batches, static_cast<std::uint64_t>(kRows / 500));
  EXPECT_LE(st.batches, static_cast<std::uint64_t>(kRows / 2));
  RunReader r(db());  // concurrent reader while the writer is still open
  const auto ps = r.plant_state("big");
  ASSERT_EQ(ps.size(), static_cast<std::size_t>(kRows));
  EXPECT_EQ(ps.back().step, kRows - 1);
}

TEST_F(RecordingTest, DuplicateRowIsCountedNotFatal) {
  RunWriter w(db());
  w.begin_run(make_run("dup"));
  w.push(plant(0));
  w.push(plant(0));
  w.push(plant(1));
  const auto st = w.flush();
  EXPECT_EQ(st.rows_committed, 2u);
  EXPECT_EQ(st.rows_failed, 1u);
  EXPECT_FALSE(w.last_error().empty());
}

TEST_F(RecordingTest, PushBeforeBeginRunThrows) {
  RunWriter w(db());
  EXPECT_THROW(w.push(plant(0)), std::logic_error);
  EXPECT_THROW(w.end_run(), std::logic_error);
}

TEST_F(RecordingTest, KillNineMidRunKeepsCommittedRows) {
  constexpr int kFlushed = 3000;
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // Child: no gtest macros here, just exit codes.
    ::close(fds[0]);
    try {
      RunWriter w(db(), WriterOptions{200, std::chrono::milliseconds(5)});
      w.begin_run(make_run("killed"));
      for (int k = 0; k < kFlushed; ++k) w.push(plant(k));
      w.flush();
      const char ok = 'F';
      if (::write(fds[1], &ok, 1) != 1) ::_exit(3);
      // Keep writing so the kill lands amid open transactions.
      for (std::int64_t k = kFlushed;; ++k) {
        w.push(plant(k));
        if (k % 100 == 0) ::usleep(100);
      }
    } catch (...) {
      ::_exit(2);
    }
  }
  ChildGuard guard{pid};
  ::close(fds[1]);
  char c = 0;
  ASSERT_EQ(::read(fds[0], &c, 1), 1) << "child failed before flush";
  ASSERT_EQ(c, 'F');
  ::close(fds[0]);
  ::usleep(30000);  // let it get some batches further
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  guard.reaped = true;
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);

  RunReader r(db());
  const auto run = r.find_run("killed");
  ASSERT_TRUE(run.has_value());
  EXPECT_FALSE(run->complete);
  EXPECT_EQ(r.incomplete_runs(), std::vector<std::string>{"killed"});
  const auto ps = r.plant_state("killed");
  ASSERT_GE(ps.size(), static_cast<std::size_t>(kFlushed));
  for (std::size_t k = 0; k < ps.size(); ++k) {  // a gap-free prefix: whole batches only
    ASSERT_EQ(ps[k].step, static_cast<std::int64_t>(k));
    ASSERT_EQ(ps[k].x, plant(static_cast<std::int64_t>(k)).x);
  }
  // The recovered file is still writable by a new recorder (WAL replay is sound).
  RunWriter again(db());
  again.begin_run(make_run("after"));
  again.end_run();
}

TEST_F(RecordingTest, SelfKillAfterFlushKeepsRows) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    try {
      RunWriter w(db());
      w.begin_run(make_run("self"));
      for (int k = 0; k < 100; ++k) w.push(plant(k));
      w.flush();
      for (int k = 100; k < 200; ++k) w.push(plant(k));  // queued, maybe not written
      ::raise(SIGKILL);
    } catch (...) {
    }
    ::_exit(2);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status));
  RunReader r(db());
  const auto ps = r.plant_state("self");
  EXPECT_GE(ps.size(), 100u);
  EXPECT_LE(ps.size(), 200u);
}

TEST_F(RecordingTest, NewerSchemaVersionRejected) {
  { RunWriter w(db()); }
  const int newer = kSchemaVersion + 1;
  raw_exec(db(), ("PRAGMA user_version = " + std::to_string(newer)).c_str());
  try {
    RunReader r(db());
    FAIL() << "expected SchemaVersionError";
  } catch (const SchemaVersionError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(db().string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("version " + std::to_string(newer)), std::string::npos) << msg;
    EXPECT_NE(msg.find("newer"), std::string::npos) << msg;
    EXPECT_NE(msg.find(std::to_string(kSchemaVersion)), std::string::npos) << msg;
    EXPECT_EQ(e.found(), newer);
    EXPECT_EQ(e.expected(), kSchemaVersion);
  }
  EXPECT_THROW(RunWriter w(db()), SchemaVersionError);
}

// A version 1 file (before controller_change's typed fields and the plant's true state) is read
// as it is and migrated in place, additively (1 -> 2 -> 3), by the first writer that opens it:
// no recorded row is lost.
TEST_F(RecordingTest, VersionOneFileIsReadAndMigratedInPlace) {
  PlantStateRow old_state = plant(5);
  old_state.x_true = old_state.x;  // what version 3 makes of a version 1 row
  old_state.disturbance = {};
  {
    RunWriter w(db());
    w.begin_run(make_run("old"));
    w.push(EventRow{3, "controller_change", "blender", "region 1: - -> a", ControllerChange{1, "-", "a", 10}});
    w.push(plant(5));
    w.end_run();
  }
  // Turn it into what version 1 wrote (SQLite >= 3.35 drops columns).
  raw_exec(db(), "ALTER TABLE events DROP COLUMN region; ALTER TABLE events DROP COLUMN from_controller;"
                 "ALTER TABLE events DROP COLUMN to_controller; ALTER TABLE events DROP COLUMN strength;"
                 "ALTER TABLE plant_state DROP COLUMN xt1; ALTER TABLE plant_state DROP COLUMN xt2;"
                 "ALTER TABLE plant_state DROP COLUMN xt3; ALTER TABLE plant_state DROP COLUMN xt4;"
                 "ALTER TABLE plant_state DROP COLUMN xt5; ALTER TABLE plant_state DROP COLUMN xt6;"
                 "ALTER TABLE plant_state DROP COLUMN d1; ALTER TABLE plant_state DROP COLUMN d2;"
                 "ALTER TABLE plant_state DROP COLUMN d3;"
                 "ALTER TABLE plant_state DROP COLUMN recv_ns; ALTER TABLE plant_state DROP COLUMN src_ns;"
                 "ALTER TABLE membership DROP COLUMN recv_ns; ALTER TABLE membership DROP COLUMN src_ns;"
                 "ALTER TABLE local_control DROP COLUMN recv_ns; ALTER TABLE local_control DROP COLUMN src_ns;"
                 "ALTER TABLE command DROP COLUMN recv_ns; ALTER TABLE command DROP COLUMN src_ns;"
                 "ALTER TABLE events DROP COLUMN recv_ns; ALTER TABLE events DROP COLUMN src_ns;"
                 "UPDATE meta SET value = '1' WHERE key = 'schema_version'; PRAGMA user_version = 1;");
  ASSERT_EQ(columns(db(), "plant_state").size(), 15u);
  {
    RunReader r(db());
    EXPECT_EQ(r.schema_version(), 1);
    const auto es = r.events("old");
    ASSERT_EQ(es.size(), 1u);
    EXPECT_EQ(es[0].text, "region 1: - -> a");
    EXPECT_FALSE(es[0].change.has_value());
    expect_rows(r.plant_state("old"), {old_state});
  }
  {
    RunWriter w(db());
    w.begin_run(make_run("new"));
    w.push(EventRow{4, "controller_change", "blender", "region 2: - -> b", ControllerChange{2, "-", "b", 20}});
    w.end_run();
    EXPECT_TRUE(w.last_error().empty()) << w.last_error();
  }
  RunReader r(db());
  EXPECT_EQ(r.schema_version(), kSchemaVersion);
  ASSERT_EQ(r.events("old").size(), 1u);
  EXPECT_FALSE(r.events("old")[0].change.has_value());
  const auto es = r.events("new");
  ASSERT_EQ(es.size(), 1u);
  ASSERT_TRUE(es[0].change.has_value());
  EXPECT_EQ(es[0].change->region, 2);
  EXPECT_EQ(es[0].change->to, "b");
  EXPECT_EQ(r.runs().size(), 2u);
  expect_rows(r.plant_state("old"), {old_state});
  // The migrated tables have a fresh file's columns, in its order.
  const fs::path fresh = dir_ / "fresh.db";
  { RunWriter w(fresh); }
  for (const char* table : {"plant_state", "membership", "local_control", "command", "events"})
    EXPECT_EQ(columns(db(), table), columns(fresh, table)) << table;
}

// A version 2 file, as a version 2 recorder wrote it (raw SQL), is read with xt = x and d = 0,
// exported with the version 3 columns, and migrated in place by the first writer: its rows get
// xt = x and d = 0, the new rows their own true state and disturbance.
TEST_F(RecordingTest, VersionTwoFileIsReadAndMigratedInPlace) {
  raw_exec(db(), kVersion2Sql);
  const auto v2_columns = columns(db(), "plant_state");
  ASSERT_EQ(v2_columns.size(), 15u);
  {
    RunReader r(db());
    EXPECT_EQ(r.schema_version(), 2);
    expect_rows(r.plant_state("v2run"), version2_rows());
    const auto es = r.events("v2run");
    ASSERT_EQ(es.size(), 1u);
    ASSERT_TRUE(es[0].change.has_value());
    EXPECT_EQ(es[0].change->to, "c");
    // The export has the version 3 columns, filled as the migration fills them.
    r.export_csv(dir_ / "csv2");
    const auto ps = slurp(dir_ / "csv2" / "plant_state.csv");
    EXPECT_EQ(ps.rfind("run_id,step,t,x1,x2,x3,x4,x5,x6,u_prev1,u_prev2,u_prev3,ydes1,ydes2,ydes3,"
                       "xt1,xt2,xt3,xt4,xt5,xt6,d1,d2,d3,recv_ns,src_ns\r\n", 0), 0u) << ps;
    EXPECT_NE(ps.find("v2run,0,0,0.25,-0.5,0.125,1,-2,3,0.5,0.75,-0.125,0.1,0.2,0.3,0.25,-0.5,0.125,1,-2,3,0,0,0,,\r\n"),
              std::string::npos) << ps;
  }
  EXPECT_EQ(columns(db(), "plant_state"), v2_columns);  // the reader wrote nothing
  {
    RunWriter w(db());
    w.begin_run(make_run("v3run"));
    w.push(plant(0));
    w.end_run();
    EXPECT_TRUE(w.last_error().empty()) << w.last_error();
  }
  RunReader r(db());
  EXPECT_EQ(r.schema_version(), 3);
  expect_rows(r.plant_state("v2run"), version2_rows());
  expect_rows(r.plant_state("v3run"), {plant(0)});
  ASSERT_EQ(r.events("v2run").size(), 1u);
  EXPECT_EQ(r.events("v2run")[0].change->strength, 30);
  EXPECT_EQ(r.runs().size(), 2u);
  const fs::path fresh = dir_ / "fresh.db";
  { RunWriter w(fresh); }
  EXPECT_EQ(columns(db(), "plant_state"), columns(fresh, "plant_state"));
  // The values are stored, not computed on read: raw SQL sees them in the file.
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open_v2(db().c_str(), &raw, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(raw,
                               "SELECT count(*) FROM plant_state WHERE run_id = 'v2run' AND xt1 = x1 AND xt2 = x2"
                               " AND xt3 = x3 AND xt4 = x4 AND xt5 = x5 AND xt6 = x6 AND d1 = 0 AND d2 = 0 AND d3 = 0"
                               " AND typeof(d1) = 'real'",
                               -1, &st, nullptr),
            SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_EQ(sqlite3_column_int(st, 0), 2);
  sqlite3_finalize(st);
  sqlite3_close(raw);
}

TEST_F(RecordingTest, OlderOrForeignSchemaRejected) {
  raw_exec(db(), "CREATE TABLE something(a); PRAGMA user_version = 0;");
  try {
    RunReader r(db());
    FAIL() << "expected SchemaVersionError";
  } catch (const SchemaVersionError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(db().string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("older"), std::string::npos) << msg;
    EXPECT_EQ(e.found(), 0);
  }
  // The writer refuses too, and leaves the foreign file alone (no WAL switch).
  EXPECT_THROW(RunWriter w(db()), SchemaVersionError);
  EXPECT_FALSE(fs::exists(dir_ / "run.db-wal"));
}

TEST_F(RecordingTest, MissingFileIsAnErrorNotCreated) {
  try {
    RunReader r(db());
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(db().string()), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(db()));
}

TEST_F(RecordingTest, EmptyDatabaseHasNoRuns) {
  { RunWriter w(db()); }
  RunReader r(db());
  EXPECT_TRUE(r.empty());
  EXPECT_TRUE(r.runs().empty());
}

TEST_F(RecordingTest, IncompleteRunFlagged) {
  {
    RunWriter w(db());
    w.begin_run(make_run("done"));
    w.end_run();
    w.begin_run(make_run("cut"));
    w.push(plant(0));
  }  // destructor flushes but does not end the run
  RunReader r(db());
  EXPECT_EQ(r.incomplete_runs(), std::vector<std::string>{"cut"});
  const auto run = r.find_run("cut");
  ASSERT_TRUE(run.has_value());
  EXPECT_FALSE(run->complete);
  EXPECT_FALSE(run->ended_at.has_value());
  EXPECT_EQ(r.plant_state("cut").size(), 1u);
  EXPECT_EQ(incomplete_run_warning("cut"),
            "run cut is incomplete (recorder stopped before end_run)");
}

TEST_F(RecordingTest, ReaderNeverModifiesFile) {
  {
    RunWriter w(db());
    w.begin_run(make_run("r"));
    for (int k = 0; k < 50; ++k) w.push(plant(k));
    w.end_run();
  }
  const auto before = slurp(db());
  struct stat st_before {};
  ASSERT_EQ(::stat(db().c_str(), &st_before), 0);
  // Write permission removed: any attempt to write the database would fail loudly.
  fs::permissions(db(), fs::perms::owner_read | fs::perms::group_read | fs::perms::others_read);
  {
    RunReader r(db());
    EXPECT_EQ(r.plant_state("r").size(), 50u);
    EXPECT_EQ(r.incomplete_runs().size(), 0u);
    r.export_csv(dir_ / "csv");
  }
  struct stat st_after {};
  ASSERT_EQ(::stat(db().c_str(), &st_after), 0);
  EXPECT_EQ(st_after.st_size, st_before.st_size);
  EXPECT_EQ(st_after.st_mtim.tv_sec, st_before.st_mtim.tv_sec);
  EXPECT_EQ(st_after.st_mtim.tv_nsec, st_before.st_mtim.tv_nsec);
  EXPECT_EQ(slurp(db()), before);
  // No WAL content was produced by the reader.
  EXPECT_TRUE(!fs::exists(dir_ / "run.db-wal") || fs::file_size(dir_ / "run.db-wal") == 0);
}

TEST_F(RecordingTest, WriterUsesWal) {
  RunWriter w(db());
  w.begin_run(make_run("r"));
  w.push(plant(0));
  w.flush();
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open_v2(db().c_str(), &raw, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(raw, "PRAGMA journal_mode", -1, &s, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(s), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(s, 0)), "wal");
  sqlite3_finalize(s);
  sqlite3_close(raw);
}

// The recorder's receive and source times of every loop table and the events are stored as
// given (int64 ns, beyond 2^53 so a REAL would round them) and read back; a row without them
// (in-process tools) stores NULL and reads back without them.
TEST_F(RecordingTest, SampleTimesRoundTripAndNullWhenAbsent) {
  const SampleTimes t0{1766280000123456789, 1766280000123400001};
  const SampleTimes t1{t0.recv_ns + 7, t0.src_ns + 11};
  PlantStateRow p0 = plant(0), p1 = plant(1);
  p0.times = t0;
  MembershipRow m{.step = 0, .theta1 = 0.1, .theta2 = 0.2, .mu = {0.25, 0.25, 0.25, 0.25}, .outside = false, .times = t1};
  LocalControlRow l{.step = 0, .region = 2, .controller_id = "c2", .u = {}, .du = {}, .status = 0, .iterations = 3,
                    .solve_us = 4.5, .times = t0};
  CommandRow c{.step = 0, .u = {1, 2, 3}, .regions_mask = 15, .degraded = false, .times = t1};
  EventRow e{.step = 0, .kind = "start", .source = "plant", .text = "", .change = std::nullopt, .times = t0};
  {
    RunWriter w(db());
    w.begin_run(make_run("times"));
    w.push(p0);
    w.push(p1);
    w.push(m);
    w.push(l);
    w.push(c);
    w.push(e);
    w.push(EventRow{1, "recording_complete", "recorder", "{}"});
    w.end_run();
    EXPECT_TRUE(w.last_error().empty()) << w.last_error();
  }
  RunReader r(db());
  expect_rows(r.plant_state("times"), {p0, p1});
  ASSERT_EQ(r.membership("times").size(), 1u);
  EXPECT_EQ(r.membership("times")[0].times, t1);
  ASSERT_EQ(r.local_control("times").size(), 1u);
  EXPECT_EQ(r.local_control("times")[0].times, t0);
  ASSERT_EQ(r.commands("times").size(), 1u);
  EXPECT_EQ(r.commands("times")[0].times, t1);
  const auto es = r.events("times");
  ASSERT_EQ(es.size(), 2u);
  EXPECT_EQ(es[0].times, t0);
  EXPECT_FALSE(es[1].times.has_value());
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open_v2(db().c_str(), &raw, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(raw,
                               "SELECT typeof(recv_ns), typeof(src_ns), recv_ns FROM plant_state WHERE run_id = 'times'"
                               " ORDER BY step",
                               -1, &st, nullptr),
            SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "integer");
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 1)), "integer");
  EXPECT_EQ(sqlite3_column_int64(st, 2), t0.recv_ns);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "null");
  sqlite3_finalize(st);
  sqlite3_close(raw);
}
