#include <charconv>
#include <fstream>

#include "recording/csv.hpp"
#include "recording/sqlite_util.hpp"

namespace tsmpc::recording {

using detail::read_times;
using detail::Stmt;
using detail::times_columns;

namespace {

RunInfo read_run(const Stmt& s) {
  RunInfo r;
  r.run_id = s.col_text(0);
  r.started_at = s.col_text(1);
  if (!s.col_null(2)) r.ended_at = s.col_text(2);
  r.mode = s.col_text(3);
  r.scenario = s.col_text(4);
  r.config_json = s.col_text(5);
  r.complete = s.col_int(6) != 0;
  return r;
}

constexpr const char* kRunColumns =
    "SELECT run_id, started_at, ended_at, mode, scenario, config_json, complete FROM runs";

template <typename Row, typename Fill>
std::vector<Row> load(sqlite3* db, const std::string& sql, std::string_view run_id, Fill fill) {
  Stmt s(db, sql);
  s.bind(1, run_id);
  std::vector<Row> rows;
  while (s.step()) fill(rows.emplace_back(), s);
  return rows;
}

// tsmpc_array(v1, ..., vn): the JSON array a RunWriter writes of those values (NULL as 0, as a
// RunReader reads it), for the export of an older file; SQL's json_array prints 15 digits.
void json_array_function(sqlite3_context* ctx, int argc, sqlite3_value** argv) {
  std::vector<double> v(static_cast<std::size_t>(argc));
  for (int i = 0; i < argc; ++i) v[static_cast<std::size_t>(i)] = sqlite3_value_double(argv[i]);
  std::string text;
  detail::append_json_array(text, v);
  sqlite3_result_text(ctx, text.data(), static_cast<int>(text.size()), SQLITE_TRANSIENT);
}

// Every column of `table` in the current schema's order; an older file's missing columns are
// filled as its migration fills them.
std::string export_query(std::string_view table, int version) {
  const std::string times = version >= 3 ? ", recv_ns, src_ns" : ", NULL AS recv_ns, NULL AS src_ns";
  const auto a = [](std::string_view prefix, int n) { return "tsmpc_array(" + detail::numbered(prefix, n) + ")"; };
  if (version < 4 && table == "plant_state")
    return "SELECT run_id, step, t, " + a("x", 6) + " AS x, " + a("u_prev", 3) + " AS u_prev, " + a("ydes", 3) +
           " AS ydes, " + (version >= 3 ? a("xt", 6) + " AS x_true, " + a("d", 3) : a("x", 6) + " AS x_true, tsmpc_array(0, 0, 0)") +
           " AS d" + times + " FROM plant_state";
  if (version < 4 && table == "membership")
    return "SELECT run_id, step, tsmpc_array(theta1, theta2) AS theta, " + a("mu", 4) + " AS mu, outside" + times +
           " FROM membership";
  if (version < 4 && table == "local_control")
    return "SELECT run_id, step, region, controller_id, " + a("u", 3) + " AS u, " + a("du", 3) +
           " AS du, status, iterations, solve_us" + times + " FROM local_control";
  if (version < 4 && table == "command")
    return "SELECT run_id, step, " + a("u", 3) + " AS u, regions_mask, degraded" + times + " FROM command";
  std::string q = "SELECT *";
  if (table == "events" && version < 2) q += ", NULL AS region, NULL AS from_controller, NULL AS to_controller, NULL AS strength";
  if (table == "events" && version < 3) q += ", NULL AS recv_ns, NULL AS src_ns";
  return q + " FROM " + std::string(table);
}

}  // namespace

RunReader::RunReader(const std::filesystem::path& file) : file_(file) {
  // open_v2 with READONLY fails on a missing file instead of creating one.
  db_ = detail::open_db(file_, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX);
  version_ = detail::check_schema(db_.get(), file_, 1);
  if (version_ < kSchemaVersion &&
      sqlite3_create_function_v2(db_.get(), "tsmpc_array", -1, SQLITE_UTF8 | SQLITE_DETERMINISTIC, nullptr,
                                 json_array_function, nullptr, nullptr, nullptr) != SQLITE_OK)
    throw std::runtime_error(file_.string() + ": " + sqlite3_errmsg(db_.get()));
}

RunReader::~RunReader() = default;
RunReader::RunReader(RunReader&&) noexcept = default;
RunReader& RunReader::operator=(RunReader&&) noexcept = default;

std::vector<RunInfo> RunReader::runs() const {
  Stmt s(db_.get(), std::string(kRunColumns) + " ORDER BY started_at, run_id");
  std::vector<RunInfo> out;
  while (s.step()) out.push_back(read_run(s));
  return out;
}

bool RunReader::empty() const { return detail::query_int(db_.get(), "SELECT count(*) FROM runs") == 0; }

std::optional<RunInfo> RunReader::find_run(std::string_view run_id) const {
  Stmt s(db_.get(), std::string(kRunColumns) + " WHERE run_id = ?1");
  s.bind(1, run_id);
  if (!s.step()) return std::nullopt;
  return read_run(s);
}

std::vector<std::string> RunReader::incomplete_runs() const {
  Stmt s(db_.get(), "SELECT run_id FROM runs WHERE complete = 0 ORDER BY started_at, run_id");
  std::vector<std::string> out;
  while (s.step()) out.push_back(s.col_text(0));
  return out;
}

std::vector<PlantStateRow> RunReader::plant_state(std::string_view run_id) const {
  return detail::read_plant_state({db_.get(), file_, version_}, run_id);
}

std::vector<MembershipRow> RunReader::membership(std::string_view run_id) const {
  return detail::read_membership({db_.get(), file_, version_}, run_id);
}

std::vector<LocalControlRow> RunReader::local_control(std::string_view run_id) const {
  return detail::read_local_control({db_.get(), file_, version_}, run_id);
}

std::vector<CommandRow> RunReader::commands(std::string_view run_id) const {
  return detail::read_commands({db_.get(), file_, version_}, run_id);
}

std::vector<ControllerConfigRow> RunReader::controller_configs(std::string_view run_id) const {
  return load<ControllerConfigRow>(
      db_.get(),
      "SELECT region, controller_id, method, nc, np, lambda_json, strength, received_step"
      " FROM controller_config WHERE run_id = ?1 ORDER BY received_step, region, controller_id,"
      " rowid",
      run_id, [](ControllerConfigRow& r, const Stmt& s) {
        r.region = static_cast<int>(s.col_int(0));
        r.controller_id = s.col_text(1);
        r.method = s.col_text(2);
        r.nc = static_cast<int>(s.col_int(3));
        r.np = static_cast<int>(s.col_int(4));
        r.lambda_json = s.col_text(5);
        r.strength = static_cast<int>(s.col_int(6));
        r.received_step = s.col_int(7);
      });
}

std::vector<EventRow> RunReader::events(std::string_view run_id) const {
  return load<EventRow>(db_.get(),
                        std::string(version_ >= 2 ? "SELECT step, kind, source, text, region, from_controller,"
                                                    " to_controller, strength"
                                                  : "SELECT step, kind, source, text, NULL, NULL, NULL, NULL") +
                            times_columns(version_) + " FROM events WHERE run_id = ?1 ORDER BY step, rowid",
                        run_id, [](EventRow& r, const Stmt& s) {
                          r.step = s.col_int(0);
                          r.kind = s.col_text(1);
                          r.source = s.col_text(2);
                          r.text = s.col_text(3);
                          if (!s.col_null(4))
                            r.change = ControllerChange{static_cast<int>(s.col_int(4)), s.col_text(5), s.col_text(6),
                                                        static_cast<int>(s.col_int(7))};
                          r.times = read_times(s, 8);
                        });
}

std::vector<std::filesystem::path> RunReader::export_csv(const std::filesystem::path& dir) const {
  std::filesystem::create_directories(dir);
  std::vector<std::filesystem::path> written;
  for (const char* table : detail::kTables) {
    const auto path = dir / (std::string(table) + ".csv");
    std::ofstream out(path, std::ios::binary);
    if (!out) throw std::runtime_error("cannot write " + path.string());
    // Table names come from our own constant list, never from input.
    Stmt s(db_.get(), export_query(table, version_));
    const int ncol = sqlite3_column_count(s.get());
    for (int c = 0; c < ncol; ++c) {
      if (c) out << ',';
      out << csv_field(sqlite3_column_name(s.get(), c));
    }
    out << "\r\n";
    while (s.step()) {
      for (int c = 0; c < ncol; ++c) {
        if (c) out << ',';
        switch (sqlite3_column_type(s.get(), c)) {
          case SQLITE_NULL:
            break;
          case SQLITE_INTEGER:
            out << s.col_int(c);
            break;
          case SQLITE_FLOAT: {
            // Shortest round-trip form: sqlite's own text conversion keeps only 15 digits.
            char buf[32];
            const auto res = std::to_chars(buf, buf + sizeof buf, s.col_double(c));
            out.write(buf, res.ptr - buf);
            break;
          }
          default:
            out << csv_field(s.col_text(c));
        }
      }
      out << "\r\n";
    }
    if (!out.flush()) throw std::runtime_error("error writing " + path.string());
    written.push_back(path);
  }
  return written;
}

}  // namespace tsmpc::recording
