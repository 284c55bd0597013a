#include <gtest/gtest.h>
#include <sqlite3.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>
#include <variant>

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
  r.x.resize(6);
  for (int i = 0; i < 6; ++i) r.x[i] = 0.1 * i + 1e-3 * static_cast<double>(k) + 1.0 / 3.0;
  r.u_prev = {1.5, -2.25, 1e-9 * static_cast<double>(k)};
  r.ydes = {0.1, 0.2, 0.3};
  r.x_true.resize(6);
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

// What kVersion2Sql's plant_state rows are, with the values its migration gives them.
std::vector<PlantStateRow> version2_rows() {
  std::vector<PlantStateRow> rows(2);
  rows[0] = {0, 0.0, {0.25, -0.5, 0.125, 1.0, -2.0, 3.0}, {0.5, 0.75, -0.125}, {0.1, 0.2, 0.3}, {}, {}};
  rows[1] = {1, 0.01, {0.3, -0.4, 0.2, 1.5, -2.5, 3.5}, {0.6, 0.7, -0.1}, {0.1, 0.2, 0.3}, {}, {}};
  for (auto& r : rows) {
    r.x_true = r.x;
    r.disturbance = {0, 0, 0};
  }
  return rows;
}

// The version 3 schema as that version created it.
constexpr const char* kVersion3Sql = R"sql(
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
  xt1 REAL, xt2 REAL, xt3 REAL, xt4 REAL, xt5 REAL, xt6 REAL,
  d1 REAL, d2 REAL, d3 REAL, recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE membership(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, theta1 REAL, theta2 REAL,
  mu1 REAL, mu2 REAL, mu3 REAL, mu4 REAL, outside INTEGER NOT NULL,
  recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
CREATE TABLE local_control(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, region INTEGER NOT NULL,
  controller_id TEXT NOT NULL,
  u1 REAL, u2 REAL, u3 REAL, du1 REAL, du2 REAL, du3 REAL,
  status INTEGER, iterations INTEGER, solve_us REAL, recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step, region, controller_id)) WITHOUT ROWID;
CREATE TABLE command(
  run_id TEXT NOT NULL, step INTEGER NOT NULL, u1 REAL, u2 REAL, u3 REAL,
  regions_mask INTEGER NOT NULL, degraded INTEGER NOT NULL, recv_ns INTEGER, src_ns INTEGER,
  PRIMARY KEY(run_id, step)) WITHOUT ROWID;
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
INSERT INTO meta VALUES('schema_version', '3');
PRAGMA user_version = 3;
)sql";

// Writes rows as a version 3 recorder did: fixed REAL columns bound as doubles.
class Version3File {
 public:
  using Value = std::variant<std::nullptr_t, std::int64_t, double, std::string>;
  explicit Version3File(const fs::path& file) {
    EXPECT_EQ(sqlite3_open(file.c_str(), &db_), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db_, kVersion3Sql, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db_);
  }
  ~Version3File() { sqlite3_close(db_); }
  Version3File(const Version3File&) = delete;
  Version3File& operator=(const Version3File&) = delete;

  void run(const std::string& id) {
    insert("runs", {id, std::string("2024-01-01T00:00:00.000Z"), std::string("2024-01-01T00:00:01.000Z"),
                    std::string("lockstep"), std::string("step_roll"), std::string("{}"), std::int64_t{1}});
  }
  void plant(const std::string& id, const PlantStateRow& r) {
    std::vector<Value> v{id, r.step, r.t};
    for (const auto* a : {&r.x, &r.u_prev, &r.ydes, &r.x_true, &r.disturbance}) v.insert(v.end(), a->begin(), a->end());
    insert("plant_state", times(std::move(v), r.times));
  }
  void membership(const std::string& id, const MembershipRow& r) {
    std::vector<Value> v{id, r.step};
    for (const auto* a : {&r.theta, &r.mu}) v.insert(v.end(), a->begin(), a->end());
    v.emplace_back(std::int64_t{r.outside});
    insert("membership", times(std::move(v), r.times));
  }
  void local(const std::string& id, const LocalControlRow& r) {
    std::vector<Value> v{id, r.step, std::int64_t{r.region}, r.controller_id};
    for (const auto* a : {&r.u, &r.du}) v.insert(v.end(), a->begin(), a->end());
    v.insert(v.end(), {std::int64_t{r.status}, std::int64_t{r.iterations}, r.solve_us});
    insert("local_control", times(std::move(v), r.times));
  }
  void command(const std::string& id, const CommandRow& r) {
    std::vector<Value> v{id, r.step};
    v.insert(v.end(), r.u.begin(), r.u.end());
    v.insert(v.end(), {r.regions_mask, std::int64_t{r.degraded}});
    insert("command", times(std::move(v), r.times));
  }
  void event(const std::string& id, const EventRow& e) {
    std::vector<Value> v{id, e.step, e.kind, e.source, e.text};
    if (e.change)
      v.insert(v.end(), {std::int64_t{e.change->region}, e.change->from, e.change->to, std::int64_t{e.change->strength}});
    else
      v.insert(v.end(), 4, nullptr);
    insert("events", times(std::move(v), e.times));
  }

 private:
  static std::vector<Value> times(std::vector<Value> v, const std::optional<SampleTimes>& t) {
    v.push_back(t ? Value{t->recv_ns} : Value{nullptr});
    v.push_back(t ? Value{t->src_ns} : Value{nullptr});
    return v;
  }
  void insert(const std::string& table, const std::vector<Value>& values) {
    std::string sql = "INSERT INTO " + table + " VALUES(";
    for (std::size_t i = 0; i < values.size(); ++i) sql += i ? ", ?" : "?";
    sqlite3_stmt* s = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(db_, (sql + ")").c_str(), -1, &s, nullptr), SQLITE_OK) << sqlite3_errmsg(db_);
    for (std::size_t i = 0; i < values.size(); ++i) {
      const int c = static_cast<int>(i) + 1;
      std::visit(
          [&](const auto& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, std::nullptr_t>) sqlite3_bind_null(s, c);
            else if constexpr (std::is_same_v<T, std::int64_t>) sqlite3_bind_int64(s, c, x);
            else if constexpr (std::is_same_v<T, double>) sqlite3_bind_double(s, c, x);
            else sqlite3_bind_text(s, c, x.c_str(), -1, SQLITE_TRANSIENT);
          },
          values[i]);
    }
    EXPECT_EQ(sqlite3_step(s), SQLITE_DONE) << table << ": " << sqlite3_errmsg(db_);
    sqlite3_finalize(s);
  }
  sqlite3* db_ = nullptr;
};

// Bit for bit, sizes included (-0.0 differs from 0.0).
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same(const std::vector<PlantStateRow>& got, const std::vector<PlantStateRow>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE("plant_state step " + std::to_string(want[k].step));
    EXPECT_EQ(got[k].step, want[k].step);
    EXPECT_TRUE(same_bits(got[k].t, want[k].t));
    EXPECT_TRUE(same_bits(got[k].x, want[k].x));
    EXPECT_TRUE(same_bits(got[k].u_prev, want[k].u_prev));
    EXPECT_TRUE(same_bits(got[k].ydes, want[k].ydes));
    EXPECT_TRUE(same_bits(got[k].x_true, want[k].x_true));
    EXPECT_TRUE(same_bits(got[k].disturbance, want[k].disturbance));
    EXPECT_EQ(got[k].times, want[k].times);
  }
}
void expect_same(const std::vector<MembershipRow>& got, const std::vector<MembershipRow>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE("membership step " + std::to_string(want[k].step));
    EXPECT_EQ(got[k].step, want[k].step);
    EXPECT_TRUE(same_bits(got[k].theta, want[k].theta));
    EXPECT_TRUE(same_bits(got[k].mu, want[k].mu));
    EXPECT_EQ(got[k].outside, want[k].outside);
    EXPECT_EQ(got[k].times, want[k].times);
  }
}
void expect_same(const std::vector<LocalControlRow>& got, const std::vector<LocalControlRow>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE("local_control step " + std::to_string(want[k].step) + " region " + std::to_string(want[k].region));
    EXPECT_EQ(got[k].step, want[k].step);
    EXPECT_EQ(got[k].region, want[k].region);
    EXPECT_EQ(got[k].controller_id, want[k].controller_id);
    EXPECT_TRUE(same_bits(got[k].u, want[k].u));
    EXPECT_TRUE(same_bits(got[k].du, want[k].du));
    EXPECT_EQ(got[k].status, want[k].status);
    EXPECT_EQ(got[k].iterations, want[k].iterations);
    EXPECT_TRUE(same_bits(got[k].solve_us, want[k].solve_us));
    EXPECT_EQ(got[k].times, want[k].times);
  }
}
void expect_same(const std::vector<CommandRow>& got, const std::vector<CommandRow>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE("command step " + std::to_string(want[k].step));
    EXPECT_EQ(got[k].step, want[k].step);
    EXPECT_TRUE(same_bits(got[k].u, want[k].u));
    EXPECT_EQ(got[k].regions_mask, want[k].regions_mask);
    EXPECT_EQ(got[k].degraded, want[k].degraded);
    EXPECT_EQ(got[k].times, want[k].times);
  }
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
  MembershipRow m{7, {0.25, -0.5}, {0.1, 0.2, 0.3, 0.4}, true};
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
  EXPECT_EQ(ms[0].theta, (std::vector<double>{0.25, -0.5}));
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
  EXPECT_EQ(ps.rfind("run_id,step,t,x,u_prev,ydes,x_true,d,recv_ns,src_ns\r\n", 0), 0u) << ps;
  EXPECT_NE(ps.find("r1,0,0,\"[0.3333333333333333,"), std::string::npos) << ps;
  // After ydes: x_true[0] (1/3 - 1e-4, shortest round-trip form) ... and the disturbance of step 0.
  EXPECT_NE(ps.find(",\"[0.1,0.2,0.3]\",\"[0.3332333333333333,"), std::string::npos) << ps;
  EXPECT_NE(ps.find(",\"[0.05,-0.025,0]\",,\r\n"), std::string::npos) << ps;  // no sample times: NULL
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

// One transaction per run (tsmpc-analyze simulate): a run whose rows fail, or that never ends,
// leaves no row behind; a run that ends is stored whole.
TEST_F(RecordingTest, OneTransactionRunIsStoredWholeOrNotAtAll) {
  WriterOptions opt;
  opt.one_transaction = true;
  opt.batch_rows = 7;  // the run spans many batches
  {
    RunWriter w(db(), opt);
    w.begin_run(make_run("demo"));
    for (int k = 0; k < 50; ++k) w.push(plant(k));
    w.end_run();
    const auto st = w.stats();
    EXPECT_EQ(st.rows_committed, 50u);
    EXPECT_EQ(st.rows_failed, 0u);
    EXPECT_EQ(st.batches, 1u);
  }
  {  // the same run id again: its run row fails, nothing of it is stored
    RunWriter w(db(), opt);
    w.begin_run(make_run("demo"));
    for (int k = 0; k < 50; ++k) w.push(plant(k));
    w.end_run();
    const auto st = w.stats();
    EXPECT_EQ(st.rows_committed, 0u);
    EXPECT_EQ(st.rows_failed, 50u);
    EXPECT_NE(w.last_error().find("run not stored (rolled back): "), std::string::npos) << w.last_error();
    EXPECT_NE(w.last_error().find("UNIQUE"), std::string::npos) << w.last_error();
  }
  {  // a duplicate row in the middle of a new run
    RunWriter w(db(), opt);
    w.begin_run(make_run("other"));
    for (int k = 0; k < 20; ++k) w.push(plant(k));
    w.push(plant(3));
    for (int k = 20; k < 30; ++k) w.push(plant(k));
    w.end_run();
    EXPECT_EQ(w.stats().rows_committed, 0u);
    EXPECT_EQ(w.stats().rows_failed, 31u);
  }
  {  // a writer that goes without end_run
    RunWriter w(db(), opt);
    w.begin_run(make_run("unended"));
    for (int k = 0; k < 30; ++k) w.push(plant(k));
    w.flush();
  }
  RunReader r(db());
  ASSERT_EQ(r.runs().size(), 1u);
  EXPECT_EQ(r.runs()[0].run_id, "demo");
  EXPECT_EQ(r.plant_state("demo").size(), 50u);
  EXPECT_TRUE(r.plant_state("other").empty());
  EXPECT_TRUE(r.plant_state("unended").empty());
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
// as it is and migrated in place (1 -> 2 -> 3 -> 4) by the first writer that opens it: no
// recorded row is lost.
TEST_F(RecordingTest, VersionOneFileIsReadAndMigratedInPlace) {
  PlantStateRow old_state = plant(5);
  old_state.x_true = old_state.x;  // what the migration makes of a version 1 row
  old_state.disturbance = {0, 0, 0};
  {
    Version3File v3(db());
    v3.run("old");
    v3.event("old", EventRow{3, "controller_change", "blender", "region 1: - -> a", ControllerChange{1, "-", "a", 10}});
    v3.plant("old", plant(5));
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

// A version 2 file, as a version 2 recorder wrote it (raw SQL), is read with x_true = x and
// d = 0, exported with the current columns, and migrated in place by the first writer: its rows
// get x_true = x and d = 0, the new rows their own true state and disturbance.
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
    // The export has the current columns, filled as the migration fills them.
    r.export_csv(dir_ / "csv2");
    const auto ps = slurp(dir_ / "csv2" / "plant_state.csv");
    EXPECT_EQ(ps.rfind("run_id,step,t,x,u_prev,ydes,x_true,d,recv_ns,src_ns\r\n", 0), 0u) << ps;
    EXPECT_NE(ps.find("v2run,0,0,\"[0.25,-0.5,0.125,1,-2,3]\",\"[0.5,0.75,-0.125]\",\"[0.1,0.2,0.3]\","
                      "\"[0.25,-0.5,0.125,1,-2,3]\",\"[0,0,0]\",,\r\n"),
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
  EXPECT_EQ(r.schema_version(), kSchemaVersion);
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
                               "SELECT count(*) FROM plant_state WHERE run_id = 'v2run' AND x_true = x"
                               " AND d = '[0,0,0]' AND json_extract(x_true, '$[5]') = json_extract(x, '$[5]')"
                               " AND typeof(x) = 'text'",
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
  MembershipRow m{.step = 0, .theta = {0.1, 0.2}, .mu = {0.25, 0.25, 0.25, 0.25}, .outside = false, .times = t1};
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

namespace {

// Values whose text a naive formatter would not bring back: the smallest subnormal, -0.0, the
// largest doubles, sums with no short decimal form.
const std::vector<double> kHardValues{std::numeric_limits<double>::denorm_min(),
                                      -0.0,
                                      1e308,
                                      0.1 + 0.2,
                                      std::numeric_limits<double>::max(),
                                      -std::numeric_limits<double>::min(),
                                      1.0 / 3.0,
                                      -123456789.12345679};

// kHardValues[i], cycling.
double hard(std::size_t i) { return kHardValues[i % kHardValues.size()]; }

// A run of another model's sizes: 2 states, 1 input, 2 outputs, 1 premise, 2 regions.
struct SmallRun {
  std::vector<PlantStateRow> ps;
  std::vector<MembershipRow> mem;
  std::vector<LocalControlRow> loc;
  std::vector<CommandRow> cmd;
};

SmallRun small_run() {
  SmallRun r;
  std::size_t n = 0;
  const auto next = [&] { return hard(n++); };
  for (std::int64_t k = 0; k < 3; ++k) {
    const std::optional<SampleTimes> times =
        k == 1 ? std::nullopt : std::optional<SampleTimes>{SampleTimes{1766280000123456789 + k, 1766280000123400001 + k}};
    r.ps.push_back({k, 0.05 * static_cast<double>(k), {next(), next()}, {next()}, {next(), next()}, {next(), next()},
                    {next()}, times});
    r.mem.push_back({k, {next()}, {next(), next()}, k == 2, times});
    for (int region = 1; region <= 2; ++region)
      r.loc.push_back({k, region, "c" + std::to_string(region), {next()}, {next()}, 0, 3 + region,
                       12.5 + static_cast<double>(k), times});  // a REAL column: SQLite keeps no -0.0
    // Bit 63 set: a mask of 64 regions is the uint64's bit pattern.
    r.cmd.push_back({k, {next()}, static_cast<std::int64_t>((std::uint64_t{1} << 63) | 3u), k == 1, times});
  }
  return r;
}

void push_all(RunWriter& w, const SmallRun& r) {
  for (const auto& x : r.ps) w.push(x);
  for (const auto& x : r.mem) w.push(x);
  for (const auto& x : r.loc) w.push(x);
  for (const auto& x : r.cmd) w.push(x);
}

void expect_run(const RunReader& reader, const std::string& id, const SmallRun& want) {
  expect_same(reader.plant_state(id), want.ps);
  expect_same(reader.membership(id), want.mem);
  expect_same(reader.local_control(id), want.loc);
  expect_same(reader.commands(id), want.cmd);
}

// One text value of raw SQL on the file.
std::string query_text(const fs::path& file, const std::string& sql) {
  sqlite3* raw = nullptr;
  std::string out = "(no row)";
  if (sqlite3_open_v2(file.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return "(cannot open)";
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(raw, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) out = sqlite3_errmsg(raw);
  else if (sqlite3_step(st) == SQLITE_ROW && sqlite3_column_text(st, 0))
    out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
  sqlite3_finalize(st);
  sqlite3_close(raw);
  return out;
}

}  // namespace

// A run of another model's sizes reads back bit for bit, beside a run of the quad-tilt-wing's
// sizes in the same file: the arrays hold each run's sizes. SQL reads them with json_extract.
TEST_F(RecordingTest, RunOfAnotherSizeRoundTripsBitForBit) {
  const SmallRun small = small_run();
  {
    RunWriter w(db());
    w.begin_run(make_run("small"));
    push_all(w, small);
    w.end_run();
    w.begin_run(make_run("qtw"));
    w.push(plant(0));
    w.end_run();
    EXPECT_TRUE(w.last_error().empty()) << w.last_error();
    EXPECT_EQ(w.stats().rows_committed, small.ps.size() + small.mem.size() + small.loc.size() + small.cmd.size() + 1);
  }
  RunReader r(db());
  expect_run(r, "small", small);
  expect_same(r.plant_state("qtw"), {plant(0)});
  // The text a RunWriter writes: shortest round-trip numbers, -0 kept.
  EXPECT_EQ(query_text(db(), "SELECT x FROM plant_state WHERE run_id = 'small' AND step = 0"), "[5e-324,-0]");
  EXPECT_EQ(query_text(db(), "SELECT ydes FROM plant_state WHERE run_id = 'small' AND step = 0"),
            "[0.30000000000000004,1.7976931348623157e+308]");
  EXPECT_EQ(query_text(db(), "SELECT json_extract(ydes, '$[1]') > 1e308 AND json_extract(u_prev, '$[0]') = 1e308"
                             " FROM plant_state WHERE run_id = 'small' AND step = 0"),
            "1");
  EXPECT_EQ(query_text(db(), "SELECT json_array_length(mu) FROM membership WHERE run_id = 'small'"), "2");
  EXPECT_EQ(query_text(db(), "SELECT regions_mask FROM command WHERE run_id = 'small' AND step = 0"),
            std::to_string(static_cast<std::int64_t>((std::uint64_t{1} << 63) | 3u)));
}

// A version 3 file (its own schema, rows bound as doubles) is read as it is, exported with the
// current columns, and migrated in place exactly: the same rows bit for bit and the same export
// before and after, the text of each array the one a RunWriter writes.
TEST_F(RecordingTest, VersionThreeFileIsReadAndMigratedExactly) {
  // A version 3 file holds the quad-tilt-wing's sizes; SQLite keeps no -0.0 in a REAL column.
  SmallRun want;
  std::size_t n = 0;  // kHardValues[1] is -0.0
  const auto next = [&] {
    if (n % kHardValues.size() == 1) ++n;
    return hard(n++);
  };
  const auto values = [&](int count) {
    std::vector<double> v;
    for (int i = 0; i < count; ++i) v.push_back(next());
    return v;
  };
  for (std::int64_t k = 0; k < 2; ++k) {
    const std::optional<SampleTimes> times = k == 0 ? std::optional<SampleTimes>{SampleTimes{1766280000123456789, 7}}
                                                    : std::nullopt;
    want.ps.push_back({k, 0.01 * static_cast<double>(k), values(6), values(3), values(3), values(6), values(3), times});
    want.mem.push_back({k, values(2), values(4), k == 1, times});
    for (int region = 1; region <= 4; ++region)
      want.loc.push_back({k, region, "m" + std::to_string(region), values(3), values(3), 0, 7, next(), times});
    want.cmd.push_back({k, values(3), 0b1011, false, times});
  }
  {
    Version3File v3(db());
    v3.run("v3run");
    for (const auto& x : want.ps) v3.plant("v3run", x);
    for (const auto& x : want.mem) v3.membership("v3run", x);
    for (const auto& x : want.loc) v3.local("v3run", x);
    for (const auto& x : want.cmd) v3.command("v3run", x);
  }
  const char* kLoopTables[] = {"plant_state", "membership", "local_control", "command"};
  {
    RunReader r(db());
    EXPECT_EQ(r.schema_version(), 3);
    expect_run(r, "v3run", want);
    r.export_csv(dir_ / "before");
  }
  { RunWriter w(db()); }  // migrates
  RunReader r(db());
  EXPECT_EQ(r.schema_version(), kSchemaVersion);
  expect_run(r, "v3run", want);
  r.export_csv(dir_ / "after");
  for (const char* table : kLoopTables) {
    const std::string before = slurp(dir_ / "before" / (std::string(table) + ".csv"));
    EXPECT_EQ(before, slurp(dir_ / "after" / (std::string(table) + ".csv"))) << table;
    EXPECT_NE(before.find("\r\nv3run,"), std::string::npos) << table << ": " << before;
  }
  EXPECT_NE(slurp(dir_ / "before" / "plant_state.csv").find(",\"[5e-324,1e+308,0.30000000000000004,"), std::string::npos)
      << slurp(dir_ / "before" / "plant_state.csv");
  EXPECT_EQ(query_text(db(), "SELECT x FROM plant_state WHERE step = 0"),
            "[5e-324,1e+308,0.30000000000000004,1.7976931348623157e+308,-2.2250738585072014e-308,"
            "0.3333333333333333]");
  const fs::path fresh = dir_ / "fresh.db";
  { RunWriter w(fresh); }
  for (const char* table : kLoopTables) EXPECT_EQ(columns(db(), table), columns(fresh, table)) << table;
  EXPECT_EQ(query_text(db(), "SELECT count(*) FROM sqlite_schema WHERE name LIKE '%_v3'"), "0");
}

// An array that is not a JSON array of numbers, or not of its run's size, is refused on read with
// the file, table, column and step named.
TEST_F(RecordingTest, MalformedArraysAreRefusedByName) {
  {
    RunWriter w(db());
    w.begin_run(make_run("r"));
    push_all(w, small_run());
    w.end_run();
  }
  struct Case {
    const char* table;
    const char* column;
    std::int64_t step;
    const char* text;
    const char* why;
  };
  const Case cases[] = {
      {"plant_state", "x", 1, "not json", "not a JSON array of numbers: 'not json'"},
      {"plant_state", "x", 1, "[1,\"a\"]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[1,2", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[1,2,]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[1,2] x", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[nan,1]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[1,inf]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[+1,2]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[.5,2]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[1e400,2]", "not a JSON array of numbers"},
      {"plant_state", "x", 1, "[1,2,3]", "3 values where the run's rows have 2"},
      {"plant_state", "x_true", 0, "[1]", "1 values where the run's rows have 2"},
      {"plant_state", "d", 2, "[]", "0 values where the run's rows have 1"},
      {"membership", "mu", 2, "{\"mu\": 1}", "not a JSON array of numbers"},
      {"membership", "theta", 1, "[1,2]", "2 values where the run's rows have 1"},
      {"local_control", "du", 0, "[1,2]", "2 values where the run's rows have 1"},
      {"command", "u", 2, "", "not a JSON array of numbers: ''"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(std::string(c.table) + "." + c.column + " = " + c.text);
    const std::string set = std::string("UPDATE ") + c.table + " SET " + c.column + " = ?1 WHERE step = " +
                            std::to_string(c.step) + (std::string(c.table) == "local_control" ? " AND region = 1" : "");
    const std::string original = query_text(db(), std::string("SELECT ") + c.column + " FROM " + c.table +
                                                      " WHERE step = " + std::to_string(c.step));
    const auto update = [&](const std::string& text) {
      sqlite3* raw = nullptr;
      ASSERT_EQ(sqlite3_open(db().c_str(), &raw), SQLITE_OK);
      sqlite3_stmt* st = nullptr;
      ASSERT_EQ(sqlite3_prepare_v2(raw, set.c_str(), -1, &st, nullptr), SQLITE_OK) << sqlite3_errmsg(raw);
      sqlite3_bind_text(st, 1, text.c_str(), -1, SQLITE_TRANSIENT);
      EXPECT_EQ(sqlite3_step(st), SQLITE_DONE) << sqlite3_errmsg(raw);
      sqlite3_finalize(st);
      sqlite3_close(raw);
    };
    update(c.text);
    RunReader r(db());
    try {
      const std::string t = c.table;
      if (t == "plant_state") r.plant_state("r");
      else if (t == "membership") r.membership("r");
      else if (t == "local_control") r.local_control("r");
      else r.commands("r");
      ADD_FAILURE() << "expected a refusal";
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      const std::string named = db().string() + ": " + c.table + "." + c.column + " at step " + std::to_string(c.step) + ": ";
      EXPECT_EQ(msg.rfind(named, 0), 0u) << msg;
      EXPECT_NE(msg.find(c.why), std::string::npos) << msg;
    }
    update(original);
    EXPECT_NO_THROW(expect_run(RunReader(db()), "r", small_run()));
  }
}

// A writer refuses, at push, a non-finite value (the loop records none) and an array of another
// size than the run's earlier rows, naming file, table, column and step; the run's other rows
// are recorded, and the next run has sizes of its own.
TEST_F(RecordingTest, NonFiniteOrMisSizedRowsAreRefusedAtPush) {
  RunWriter w(db());
  w.begin_run(make_run("r"));
  const auto refused = [&](const auto& row, const std::string& named, const std::string& why) {
    try {
      w.push(row);
      ADD_FAILURE() << "expected a refusal: " << named;
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(db().string() + ": " + named + ": ", 0), 0u) << msg;
      EXPECT_NE(msg.find(why), std::string::npos) << msg;
    }
  };
  PlantStateRow nan_row = plant(0);
  nan_row.x_true[3] = std::numeric_limits<double>::quiet_NaN();
  refused(nan_row, "plant_state.x_true at step 0", "non-finite value nan (the loop records only finite values)");
  CommandRow inf_cmd{4, {1.0, std::numeric_limits<double>::infinity(), 0.0}, 1, false};
  refused(inf_cmd, "command.u at step 4", "non-finite value inf");
  w.push(plant(0));
  PlantStateRow short_row = plant(1);
  short_row.x.pop_back();
  refused(short_row, "plant_state.x at step 1", "5 values where the run's rows have 6");
  PlantStateRow short_d = plant(1);
  short_d.disturbance.push_back(0.0);
  refused(short_d, "plant_state.d at step 1", "4 values where the run's rows have 3");
  refused(MembershipRow{1, {0.5}, {0.25, -std::numeric_limits<double>::infinity()}, false}, "membership.mu at step 1",
          "non-finite value -inf");
  w.push(MembershipRow{1, {0.5}, {0.25, 0.75}, false});
  refused(MembershipRow{2, {0.5, 0.1}, {0.25, 0.75}, false}, "membership.theta at step 2",
          "2 values where the run's rows have 1");
  refused(LocalControlRow{1, 1, "c", {1, 2}, {1}, 0, 1, 2.0}, "local_control.du at step 1",
          "1 values where the run's rows have 2");
  w.push(plant(1));
  w.end_run();
  w.begin_run(make_run("other"));
  w.push(small_run().ps[0]);
  w.end_run();
  EXPECT_TRUE(w.last_error().empty()) << w.last_error();
  EXPECT_EQ(w.stats().rows_queued, 4u);
  RunReader r(db());
  expect_same(r.plant_state("r"), {plant(0), plant(1)});
  EXPECT_EQ(r.membership("r").size(), 1u);
  EXPECT_TRUE(r.commands("r").empty());
  expect_same(r.plant_state("other"), {small_run().ps[0]});
}
