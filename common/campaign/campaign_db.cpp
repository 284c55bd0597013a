#include "campaign/campaign_db.hpp"

#include <sqlite3.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <tuple>

#include "model/limits.hpp"

namespace tsmpc::campaign {

namespace {

struct DbClose {
  void operator()(sqlite3* d) const noexcept { sqlite3_close_v2(d); }
};
using Db = std::unique_ptr<sqlite3, DbClose>;

struct StmtFinalize {
  void operator()(sqlite3_stmt* s) const noexcept { sqlite3_finalize(s); }
};

// A prepared statement; bind indexes 1-based, columns 0-based (as SQLite).
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql) : db_(db) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) != SQLITE_OK)
      throw std::runtime_error(std::string("sqlite: ") + sqlite3_errmsg(db) + " in: " + sql);
    s_.reset(s);
  }
  Stmt& bind(int i, double v) {
    check(std::isnan(v) ? sqlite3_bind_null(s_.get(), i) : sqlite3_bind_double(s_.get(), i, v));
    return *this;
  }
  Stmt& bind(int i, std::int64_t v) {
    check(sqlite3_bind_int64(s_.get(), i, v));
    return *this;
  }
  Stmt& bind(int i, const std::string& v) {
    check(sqlite3_bind_text(s_.get(), i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
  bool step() {
    const int rc = sqlite3_step(s_.get());
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw std::runtime_error(std::string("sqlite: ") + sqlite3_errmsg(db_));
  }
  void run() {
    step();
    sqlite3_reset(s_.get());
  }
  void reset() { sqlite3_reset(s_.get()); }
  double real(int c) const {
    return sqlite3_column_type(s_.get(), c) == SQLITE_NULL ? kNaN : sqlite3_column_double(s_.get(), c);
  }
  std::int64_t integer(int c) const { return sqlite3_column_int64(s_.get(), c); }
  std::string text(int c) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_.get(), c));
    return p ? std::string(p, sqlite3_column_bytes(s_.get(), c)) : std::string();
  }

 private:
  void check(int rc) const {
    if (rc != SQLITE_OK) throw std::runtime_error(std::string("sqlite: ") + sqlite3_errmsg(db_));
  }
  sqlite3* db_;
  std::unique_ptr<sqlite3_stmt, StmtFinalize> s_;
};

void exec(sqlite3* db, const std::string& sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string m = err ? err : "unknown error";
    sqlite3_free(err);
    throw std::runtime_error("sqlite: " + m);
  }
}

Db open(const std::filesystem::path& file, int flags) {
  sqlite3* d = nullptr;
  const int rc = sqlite3_open_v2(file.c_str(), &d, flags, nullptr);
  Db db(d);
  if (rc != SQLITE_OK)
    throw std::runtime_error(file.string() + ": cannot open campaign database: " +
                             (d ? sqlite3_errmsg(d) : sqlite3_errstr(rc)));
  sqlite3_busy_timeout(d, 10000);
  return db;
}

// The column list of `runs` after run_key, in schema order: the outputs' step indexes, then the
// inputs' control indexes.
std::vector<std::string> run_columns(const CampaignModel& m) {
  std::vector<std::string> c{"tuning", "sample", "seed", "factors_json", "status", "diverged", "outside",
                             "saturated", "not_settled", "failed", "outside_steps", "longest_saturation", "steps"};
  for (int i = 1; i <= m.ny(); ++i)
    for (const char* n : {"rt", "st", "ov", "se"}) c.push_back(n + std::to_string(i));
  for (int j = 1; j <= m.nu(); ++j)
    for (const char* n : {"varu", "cse", "cee"}) c.push_back(n + std::to_string(j));
  for (const char* n : {"max_abs_error", "wall_us", "error"}) c.push_back(n);
  return c;
}

// The columns of `trajectories` after run_key, step and t.
std::vector<std::string> trajectory_columns(const CampaignModel& m) {
  std::vector<std::string> c;
  for (const char* g : {"y", "ym", "ydes"})
    for (int i = 1; i <= m.ny(); ++i) c.push_back(g + std::to_string(i));
  for (const char* g : {"u", "d"})
    for (int j = 1; j <= m.nu(); ++j) c.push_back(g + std::to_string(j));
  return c;
}

std::string schema_sql(const CampaignModel& m) {
  std::string runs = "CREATE TABLE IF NOT EXISTS runs(run_key TEXT PRIMARY KEY, tuning TEXT NOT NULL, sample INTEGER NOT NULL, "
                     "seed INTEGER NOT NULL, factors_json TEXT NOT NULL, status TEXT NOT NULL, diverged INTEGER NOT NULL, "
                     "outside INTEGER NOT NULL, saturated INTEGER NOT NULL, not_settled INTEGER NOT NULL, failed INTEGER NOT NULL, "
                     "outside_steps INTEGER NOT NULL, longest_saturation INTEGER NOT NULL, steps INTEGER NOT NULL";
  const auto cols = run_columns(m);
  for (std::size_t k = 13; k + 3 < cols.size(); ++k) runs += ", " + cols[k] + " REAL";
  runs += ", max_abs_error REAL, wall_us REAL, error TEXT);";
  std::string traj = "CREATE TABLE IF NOT EXISTS trajectories(run_key TEXT NOT NULL, step INTEGER NOT NULL, t REAL";
  for (const auto& c : trajectory_columns(m)) traj += ", " + c + " REAL";
  traj += ", PRIMARY KEY(run_key, step)) WITHOUT ROWID;";
  return "CREATE TABLE IF NOT EXISTS campaign(key TEXT PRIMARY KEY, value TEXT);"
         "CREATE TABLE IF NOT EXISTS tunings(name TEXT PRIMARY KEY, method TEXT NOT NULL, tuning_yaml TEXT NOT NULL);" +
         runs + traj + "CREATE INDEX IF NOT EXISTS runs_by_tuning ON runs(tuning, sample);";
}

std::string factors_to_json(const std::map<std::string, double>& f) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : f) j[k] = v;
  return j.dump();
}

std::map<std::string, double> factors_from_json(const std::string& s) {
  std::map<std::string, double> f;
  if (s.empty()) return f;
  const nlohmann::json j = nlohmann::json::parse(s);
  for (const auto& [k, v] : j.items()) f[k] = v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>();
  return f;
}

std::map<std::string, std::string> read_meta(sqlite3* db) {
  std::map<std::string, std::string> m;
  Stmt s(db, "SELECT key, value FROM campaign");
  while (s.step()) m[s.text(0)] = s.text(1);
  return m;
}

int user_version(sqlite3* db) {
  Stmt s(db, "PRAGMA user_version");
  return s.step() ? static_cast<int>(s.integer(0)) : 0;
}

// The schema version of an existing database: 1 or kCampaignSchemaVersion, else refused naming
// the file (`doing` ends the message: what was refused).
int stored_version(sqlite3* db, const std::filesystem::path& file, const std::string& doing) {
  int v = 0;
  try {
    v = user_version(db);
    read_meta(db);
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": not a campaign database (" + e.what() + ")" + doing);
  }
  if (v != 1 && v != kCampaignSchemaVersion)
    throw std::runtime_error(file.string() + ": not a campaign database of schema version 1 or " +
                             std::to_string(kCampaignSchemaVersion) + " (user_version " + std::to_string(v) + ")" + doing);
  return v;
}

CampaignModel stored_model(sqlite3* db, int version, const std::filesystem::path& file) {
  return version == 1 ? schema1_model() : model_from_meta(read_meta(db), file.string());
}

// "A: model ... vs B: model ...", the units named when they are all that differs.
std::string models_differ(const std::string& a, const CampaignModel& ma, const std::string& b, const CampaignModel& mb) {
  const std::string da = ma.describe(), db = mb.describe();
  return a + ": " + da + " vs " + b + ": " + db + (da == db ? " (the channels' units differ)" : "");
}

void check_identity(const std::map<std::string, std::string>& have, const std::map<std::string, std::string>& want,
                    const std::string& what) {
  for (const auto& k : kIdentityKeys) {
    const auto a = have.find(k), b = want.find(k);
    const std::string va = a == have.end() ? "(none)" : a->second, vb = b == want.end() ? "(none)" : b->second;
    if (va != vb) {
      const bool long_text = va.size() > 80 || vb.size() > 80;
      throw std::runtime_error(what + ": campaign." + k + " differs" +
                               (long_text ? std::string(" (the base scenario's text changed)")
                                          : " ('" + va + "' vs '" + vb + "')") +
                               ": not the same campaign");
    }
  }
}

RunRow read_run(const Stmt& s, const CampaignModel& m) {
  RunRow r;
  int c = 0;
  r.run_key = s.text(c++);
  r.tuning = s.text(c++);
  r.sample = s.integer(c++);
  r.seed = static_cast<std::uint64_t>(s.integer(c++));
  r.factors = factors_from_json(s.text(c++));
  r.status = s.text(c++);
  r.diverged = s.integer(c++) != 0;
  r.outside = s.integer(c++) != 0;
  r.saturated = s.integer(c++) != 0;
  r.not_settled = s.integer(c++) != 0;
  r.failed = s.integer(c++) != 0;
  r.outside_steps = s.integer(c++);
  r.longest_saturation = s.integer(c++);
  r.steps = s.integer(c++);
  r.outputs.resize(static_cast<std::size_t>(m.ny()));
  r.inputs.resize(static_cast<std::size_t>(m.nu()));
  for (auto& o : r.outputs)
    for (double* v : {&o.rt, &o.st, &o.ov, &o.se}) *v = s.real(c++);
  for (auto& i : r.inputs)
    for (double* v : {&i.varu, &i.cse, &i.cee}) *v = s.real(c++);
  r.max_abs_error = s.real(c++);
  r.wall_us = s.real(c++);
  r.error = s.text(c++);
  return r;
}

std::string select_runs_sql(const CampaignModel& m) {
  std::string sql = "SELECT run_key";
  for (const auto& c : run_columns(m)) sql += ", " + c;
  return sql + " FROM runs";
}

}  // namespace

namespace {

void insert_run(Stmt& s, const RunRow& r, const CampaignModel& m) {
  if (static_cast<int>(r.outputs.size()) != m.ny() || static_cast<int>(r.inputs.size()) != m.nu())
    throw std::invalid_argument("run " + r.run_key + ": " + std::to_string(r.outputs.size()) + " outputs and " +
                                std::to_string(r.inputs.size()) + " inputs for a database of " + m.describe());
  int c = 1;
  s.bind(c++, r.run_key);
  s.bind(c++, r.tuning);
  s.bind(c++, r.sample);
  s.bind(c++, static_cast<std::int64_t>(r.seed));
  s.bind(c++, factors_to_json(r.factors));
  s.bind(c++, r.status);
  for (bool b : {r.diverged, r.outside, r.saturated, r.not_settled, r.failed}) s.bind(c++, std::int64_t{b});
  for (std::int64_t v : {r.outside_steps, r.longest_saturation, r.steps}) s.bind(c++, v);
  for (const auto& o : r.outputs)
    for (double v : {o.rt, o.st, o.ov, o.se}) s.bind(c++, v);
  for (const auto& i : r.inputs)
    for (double v : {i.varu, i.cse, i.cee}) s.bind(c++, v);
  s.bind(c++, r.max_abs_error);
  s.bind(c++, r.wall_us);
  s.bind(c++, r.error);
  s.run();
}

void insert_trajectory(Stmt& t, const std::string& run_key, const std::vector<TrajectoryRow>& rows,
                       const CampaignModel& m) {
  const auto ny = static_cast<std::size_t>(m.ny()), nu = static_cast<std::size_t>(m.nu());
  for (const auto& p : rows) {
    if (p.y.size() != ny || p.y_meas.size() != ny || p.y_des.size() != ny || p.u.size() != nu || p.d.size() != nu)
      throw std::invalid_argument("trajectory of run " + run_key + ", step " + std::to_string(p.step) +
                                  ": not sized for a database of " + m.describe());
    t.bind(1, run_key);
    t.bind(2, p.step);
    t.bind(3, p.t);
    int k = 4;
    for (const auto* a : {&p.y, &p.y_meas, &p.y_des, &p.u, &p.d})
      for (double v : *a) t.bind(k++, v);
    t.run();
  }
}

std::string insert_sql(const char* table, const std::vector<std::string>& columns) {
  std::string cols, qs;
  int i = 1;
  for (const auto& c : columns) {
    cols += (i > 1 ? ", " : "") + c;
    qs += (i > 1 ? ", ?" : "?") + std::to_string(i);
    ++i;
  }
  return std::string("INSERT INTO ") + table + "(" + cols + ") VALUES (" + qs + ")";
}

std::string insert_run_sql(const CampaignModel& m) {
  auto cols = run_columns(m);
  cols.insert(cols.begin(), "run_key");
  return insert_sql("runs", cols);
}

std::string insert_trajectory_sql(const CampaignModel& m) {
  auto cols = trajectory_columns(m);
  cols.insert(cols.begin(), {"run_key", "step", "t"});
  return insert_sql("trajectories", cols);
}

std::string select_trajectory_sql(const CampaignModel& m) {
  std::string sql = "SELECT step, t";
  for (const auto& c : trajectory_columns(m)) sql += ", " + c;
  return sql + " FROM trajectories WHERE run_key = ?1 ORDER BY step";
}

std::vector<TrajectoryRow> read_trajectory(sqlite3* db, const std::string& run_key, const CampaignModel& m) {
  std::vector<TrajectoryRow> out;
  Stmt s(db, select_trajectory_sql(m));
  s.bind(1, run_key);
  const auto ny = static_cast<std::size_t>(m.ny()), nu = static_cast<std::size_t>(m.nu());
  while (s.step()) {
    TrajectoryRow r;
    r.step = s.integer(0);
    r.t = s.real(1);
    int c = 2;
    for (auto* a : {&r.y, &r.y_meas, &r.y_des}) {
      a->resize(ny);
      for (double& v : *a) v = s.real(c++);
    }
    for (auto* a : {&r.u, &r.d}) {
      a->resize(nu);
      for (double& v : *a) v = s.real(c++);
    }
    out.push_back(std::move(r));
  }
  return out;
}

bool same(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

// Every column but wall_us.
bool same_values(const RunRow& a, const RunRow& b) {
  if (a.run_key != b.run_key || a.tuning != b.tuning || a.sample != b.sample || a.seed != b.seed ||
      a.status != b.status || a.diverged != b.diverged || a.outside != b.outside || a.saturated != b.saturated ||
      a.not_settled != b.not_settled || a.failed != b.failed || a.outside_steps != b.outside_steps ||
      a.longest_saturation != b.longest_saturation || a.steps != b.steps || a.error != b.error ||
      !same(a.max_abs_error, b.max_abs_error) || a.factors.size() != b.factors.size())
    return false;
  for (const auto& [k, v] : a.factors) {
    const auto it = b.factors.find(k);
    if (it == b.factors.end() || !same(v, it->second)) return false;
  }
  if (a.outputs.size() != b.outputs.size() || a.inputs.size() != b.inputs.size()) return false;
  for (std::size_t i = 0; i < a.outputs.size(); ++i) {
    const auto &p = a.outputs[i], &q = b.outputs[i];
    if (!same(p.rt, q.rt) || !same(p.st, q.st) || !same(p.ov, q.ov) || !same(p.se, q.se)) return false;
  }
  for (std::size_t j = 0; j < a.inputs.size(); ++j) {
    const auto &p = a.inputs[j], &q = b.inputs[j];
    if (!same(p.varu, q.varu) || !same(p.cse, q.cse) || !same(p.cee, q.cee)) return false;
  }
  return true;
}

}  // namespace

// --- the model the columns follow ----------------------------------------------------------------

std::string CampaignModel::describe() const {
  auto names = [](const std::vector<Channel>& c) {
    std::string s;
    for (const auto& x : c) s += (s.empty() ? "" : ", ") + x.name;
    return s;
  };
  return "model '" + name + "' (" + std::to_string(ny()) + (ny() == 1 ? " output: " : " outputs: ") + names(outputs) +
         "; " + std::to_string(nu()) + (nu() == 1 ? " input: " : " inputs: ") + names(inputs) + ")";
}

CampaignModel schema1_model() {
  return {"qtw", {{"phi", "rad"}, {"theta", "rad"}, {"psi", "rad"}}, {{"tau_phi", "N m"}, {"tau_theta", "N m"}, {"tau_psi", "N m"}}};
}

namespace {

std::string channels_json(const std::vector<Channel>& c) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& x : c) j.push_back({{"name", x.name}, {"unit", x.unit}});
  return j.dump();
}

std::vector<Channel> channels_from_json(const std::string& text, const std::string& where) {
  std::vector<Channel> c;
  try {
    for (const auto& x : nlohmann::json::parse(text)) c.push_back({x.at("name").get<std::string>(), x.at("unit").get<std::string>()});
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(where + ": not a list of {\"name\", \"unit\"} (" + e.what() + ")");
  }
  return c;
}

}  // namespace

void put_model(std::map<std::string, std::string>& meta, const CampaignModel& m) {
  meta["model"] = m.name;
  meta["ny"] = std::to_string(m.ny());
  meta["nu"] = std::to_string(m.nu());
  meta["outputs"] = channels_json(m.outputs);
  meta["inputs"] = channels_json(m.inputs);
}

CampaignModel model_from_meta(const std::map<std::string, std::string>& meta, const std::string& where) {
  auto get = [&](const std::string& key) -> const std::string& {
    const auto it = meta.find(key);
    if (it == meta.end()) throw std::runtime_error(where + ": campaign." + key + " missing (the model the columns follow)");
    return it->second;
  };
  CampaignModel m;
  m.name = get("model");
  m.outputs = channels_from_json(get("outputs"), where + ": campaign.outputs");
  m.inputs = channels_from_json(get("inputs"), where + ": campaign.inputs");
  for (const auto& [key, n, max] : {std::tuple{"ny", m.ny(), model::kMaxOutputs}, std::tuple{"nu", m.nu(), model::kMaxInputs}}) {
    const std::string& v = get(key);
    if (v != std::to_string(n) || n < 1 || n > max)
      throw std::runtime_error(where + ": campaign." + key + " = '" + v + "' with " + std::to_string(n) +
                               " channels listed (1.." + std::to_string(max) + " expected, and equal)");
  }
  return m;
}

// --- reader ---------------------------------------------------------------------------------------

struct CampaignReader::Impl {
  Db db;
  CampaignModel model;
};

CampaignReader::CampaignReader(const std::filesystem::path& file) : impl_(std::make_unique<Impl>()), file_(file) {
  if (!std::filesystem::exists(file)) throw std::runtime_error(file.string() + ": no such campaign database");
  impl_->db = open(file, SQLITE_OPEN_READONLY);
  impl_->model = stored_model(impl_->db.get(), stored_version(impl_->db.get(), file, ""), file);
}
CampaignReader::~CampaignReader() = default;
CampaignReader::CampaignReader(CampaignReader&&) noexcept = default;
CampaignReader& CampaignReader::operator=(CampaignReader&&) noexcept = default;

const CampaignModel& CampaignReader::model() const { return impl_->model; }

CampaignInfo CampaignReader::info() const {
  CampaignInfo i;
  i.meta = read_meta(impl_->db.get());
  i.model = impl_->model;
  Stmt s(impl_->db.get(), "SELECT name, method, tuning_yaml FROM tunings ORDER BY name");
  while (s.step()) {
    i.tunings_method[s.text(0)] = s.text(1);
    i.tunings_yaml[s.text(0)] = s.text(2);
  }
  return i;
}

std::vector<RunRow> CampaignReader::runs() const {
  std::vector<RunRow> out;
  Stmt s(impl_->db.get(), select_runs_sql(impl_->model) + " ORDER BY tuning, sample");
  while (s.step()) out.push_back(read_run(s, impl_->model));
  return out;
}

std::vector<TrajectoryRow> CampaignReader::trajectory(const std::string& run_key) const {
  return read_trajectory(impl_->db.get(), run_key, impl_->model);
}

// --- writer ---------------------------------------------------------------------------------------

struct CampaignWriter::Impl {
  Db db;
  CampaignModel model;
  std::unique_ptr<Stmt> insert_run, insert_traj;
};

CampaignWriter::CampaignWriter(const std::filesystem::path& file, const std::map<std::string, std::string>& meta)
    : impl_(std::make_unique<Impl>()), file_(file) {
  impl_->model = model_from_meta(meta, "the campaign to write into " + file.string());
  const CampaignModel& want = impl_->model;
  const bool fresh = !std::filesystem::exists(file);
  impl_->db = open(file, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  sqlite3* db = impl_->db.get();
  const int version = fresh ? kCampaignSchemaVersion : stored_version(db, file, "; refusing to write to it");
  exec(db, "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;");
  if (fresh || read_meta(db).empty()) {
    exec(db, "BEGIN IMMEDIATE");
    exec(db, schema_sql(want));
    Stmt put(db, "INSERT OR REPLACE INTO campaign(key, value) VALUES (?1, ?2)");
    auto m = meta;
    m["schema_version"] = std::to_string(kCampaignSchemaVersion);
    for (const auto& [k, v] : m) put.bind(1, k).bind(2, v).run();
    exec(db, "PRAGMA user_version = " + std::to_string(kCampaignSchemaVersion));
    exec(db, "COMMIT");
  } else {
    // A schema-1 database is the quad-tilt-wing's 3 x 3 case of the same columns: written as it is.
    if (const CampaignModel have = stored_model(db, version, file); have != want)
      throw std::runtime_error(models_differ(file.string(), have, "the campaign of base scenario " +
                                             (meta.count("base_scenario") ? meta.at("base_scenario") : std::string("?")), want) +
                               ": refusing to mix them in one database");
    check_identity(read_meta(db), meta, file.string());
  }
  impl_->insert_run = std::make_unique<Stmt>(db, insert_run_sql(want));
  impl_->insert_traj = std::make_unique<Stmt>(db, insert_trajectory_sql(want));
}
CampaignWriter::~CampaignWriter() = default;
CampaignWriter::CampaignWriter(CampaignWriter&&) noexcept = default;
CampaignWriter& CampaignWriter::operator=(CampaignWriter&&) noexcept = default;

std::map<std::string, std::string> CampaignWriter::meta() const { return read_meta(impl_->db.get()); }

std::map<std::string, std::pair<std::string, std::string>> CampaignWriter::tunings() const {
  std::map<std::string, std::pair<std::string, std::string>> t;
  Stmt s(impl_->db.get(), "SELECT name, method, tuning_yaml FROM tunings");
  while (s.step()) t[s.text(0)] = {s.text(1), s.text(2)};
  return t;
}

void CampaignWriter::put_tuning(const std::string& name, const std::string& method, const std::string& yaml) {
  const auto have = tunings();
  if (const auto it = have.find(name); it != have.end()) {
    if (it->second != std::make_pair(method, yaml))
      throw std::runtime_error(file_.string() + ": tuning '" + name + "' is stored with other values");
    return;
  }
  Stmt(impl_->db.get(), "INSERT INTO tunings(name, method, tuning_yaml) VALUES (?1, ?2, ?3)")
      .bind(1, name)
      .bind(2, method)
      .bind(3, yaml)
      .run();
}

std::vector<std::string> CampaignWriter::run_keys() const {
  std::vector<std::string> k;
  Stmt s(impl_->db.get(), "SELECT run_key FROM runs");
  while (s.step()) k.push_back(s.text(0));
  return k;
}


void CampaignWriter::write(const std::vector<RunRow>& rows, const std::vector<std::vector<TrajectoryRow>>& trajectories) {
  if (!trajectories.empty() && trajectories.size() != rows.size())
    throw std::invalid_argument("CampaignWriter::write: one trajectory per row");
  sqlite3* db = impl_->db.get();
  exec(db, "BEGIN IMMEDIATE");
  try {
    for (std::size_t n = 0; n < rows.size(); ++n) {
      insert_run(*impl_->insert_run, rows[n], impl_->model);
      if (!trajectories.empty()) insert_trajectory(*impl_->insert_traj, rows[n].run_key, trajectories[n], impl_->model);
    }
    exec(db, "COMMIT");
  } catch (...) {
    impl_->insert_run->reset();
    impl_->insert_traj->reset();
    sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

// --- merge ----------------------------------------------------------------------------------------

namespace {

// One input's tunings into the output: new ones inserted, an existing one must be the same.
void merge_tunings(Stmt& tun, std::map<std::string, std::pair<std::string, std::string>>& have, const CampaignInfo& info,
                   const std::string& name, const std::filesystem::path& output) {
  for (const auto& [t, yaml] : info.tunings_yaml) {
    const std::pair<std::string, std::string> v{info.tunings_method.at(t), yaml};
    const auto it = have.find(t);
    if (it == have.end()) {
      tun.bind(1, t).bind(2, v.first).bind(3, v.second).run();
      have[t] = v;
    } else if (it->second != v) {
      throw std::runtime_error(name + ": tuning '" + t + "' differs from the one already merged into " + output.string() +
                               " (resolve the tunings once: give every shard a copy of one database made "
                               "with --tunings-only)");
    }
  }
}

// One input's runs and trajectories into the output: a run already there must have the same values.
void merge_runs(Stmt& find, Stmt& ins, Stmt& traj, const std::filesystem::path& input, const std::filesystem::path& output,
                const CampaignModel& m, MergeSummary& sum) {
  const std::string name = input.string();
  Db in = open(input, SQLITE_OPEN_READONLY);
  Stmt rows(in.get(), select_runs_sql(m) + " ORDER BY run_key");
  while (rows.step()) {
    const RunRow r = read_run(rows, m);
    find.bind(1, r.run_key);
    const bool exists = find.step();
    const bool equal = exists && same_values(read_run(find, m), r);
    find.reset();
    if (exists && !equal)
      throw std::runtime_error(name + ": run " + r.run_key + " is also in another input or in " + output.string() +
                               ", with different values");
    if (exists) {
      ++sum.runs_same;
      continue;
    }
    insert_run(ins, r, m);
    const auto t = read_trajectory(in.get(), r.run_key, m);
    insert_trajectory(traj, r.run_key, t, m);
    sum.trajectory_rows += static_cast<std::int64_t>(t.size());
    ++sum.runs_added;
  }
}

// Every input into the output, in one transaction (all of model infos[0].model).
void merge_into(const std::vector<std::filesystem::path>& inputs, const std::vector<CampaignInfo>& infos,
                const std::filesystem::path& output, MergeSummary& sum) {
  const CampaignModel& m = infos.at(0).model;
  Db out = open(output, SQLITE_OPEN_READWRITE);
  sqlite3* o = out.get();
  exec(o, "BEGIN IMMEDIATE");
  try {
    Stmt find(o, select_runs_sql(m) + " WHERE run_key = ?1");
    Stmt ins(o, insert_run_sql(m)), traj(o, insert_trajectory_sql(m));
    Stmt tun(o, "INSERT INTO tunings(name, method, tuning_yaml) VALUES (?1, ?2, ?3)");
    std::map<std::string, std::pair<std::string, std::string>> have;
    {
      Stmt t(o, "SELECT name, method, tuning_yaml FROM tunings");
      while (t.step()) have[t.text(0)] = {t.text(1), t.text(2)};
    }
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      merge_tunings(tun, have, infos[i], inputs[i].string(), output);
      merge_runs(find, ins, traj, inputs[i], output, m, sum);
      ++sum.inputs;
    }
    exec(o, "COMMIT");
  } catch (...) {
    sqlite3_exec(o, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

}  // namespace

MergeSummary merge(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& output) {
  if (inputs.empty()) throw std::invalid_argument("merge: no input databases");
  std::vector<CampaignInfo> infos;
  for (const auto& in : inputs) {
    infos.push_back(CampaignReader(in).info());  // each must be a campaign database
    if (std::filesystem::exists(output) && std::filesystem::equivalent(in, output))
      throw std::invalid_argument("merge: " + in.string() + " is also the output");
  }
  for (std::size_t i = 1; i < inputs.size(); ++i) {
    if (infos[i].model != infos[0].model)
      throw std::runtime_error(models_differ(inputs[i].string(), infos[i].model, inputs[0].string(), infos[0].model) +
                               ": not the same campaign");
    check_identity(infos[0].meta, infos[i].meta, inputs[i].string() + " vs " + inputs[0].string());
  }

  const bool fresh = !std::filesystem::exists(output);
  MergeSummary sum;
  try {
    auto meta = infos[0].meta;
    meta["shard"] = "merged";
    put_model(meta, infos[0].model);  // a schema-1 input's output is written as schema 2
    { CampaignWriter check(output, meta); }  // creates the schema; an existing output must be the same campaign
    merge_into(inputs, infos, output, sum);
  } catch (...) {
    if (fresh) {
      std::error_code ec;
      for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(output.string() + suffix, ec);
    }
    throw;
  }
  return sum;
}

}  // namespace tsmpc::campaign
