#include <charconv>
#include <fstream>

#include "recording/csv.hpp"
#include "recording/sqlite_util.hpp"

namespace tsmpc::recording {

using detail::Stmt;

namespace {

template <std::size_t N>
int read_array(const Stmt& s, int first, std::array<double, N>& a) {
  for (std::size_t i = 0; i < N; ++i) a[i] = s.col_double(first + static_cast<int>(i));
  return first + static_cast<int>(N);
}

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

// recv_ns, src_ns at column c; nullopt when NULL (in-process rows, files before version 3).
std::optional<SampleTimes> read_times(const Stmt& s, int c) {
  if (s.col_null(c) || s.col_null(c + 1)) return std::nullopt;
  return SampleTimes{s.col_int(c), s.col_int(c + 1)};
}

// The times' select list of a file of `version` (before 3 there are none).
std::string times_columns(int version) { return version >= 3 ? ", recv_ns, src_ns" : ", NULL, NULL"; }

template <typename Row, typename Fill>
std::vector<Row> load(sqlite3* db, const std::string& sql, std::string_view run_id, Fill fill) {
  Stmt s(db, sql);
  s.bind(1, run_id);
  std::vector<Row> rows;
  while (s.step()) fill(rows.emplace_back(), s);
  return rows;
}

// Every column of `table` in the current schema's order; an older file's missing columns are
// filled as its migration fills them.
std::string export_query(std::string_view table, int version) {
  std::string q = "SELECT *";
  if (table == "events" && version < 2) q += ", NULL AS region, NULL AS from_controller, NULL AS to_controller, NULL AS strength";
  if (table == "plant_state" && version < 3)
    q += ", x1 AS xt1, x2 AS xt2, x3 AS xt3, x4 AS xt4, x5 AS xt5, x6 AS xt6, 0.0 AS d1, 0.0 AS d2, 0.0 AS d3";
  if (version < 3 && (table == "plant_state" || table == "membership" || table == "local_control" ||
                      table == "command" || table == "events"))
    q += ", NULL AS recv_ns, NULL AS src_ns";
  return q + " FROM " + std::string(table);
}

}  // namespace

RunReader::RunReader(const std::filesystem::path& file) : file_(file) {
  // open_v2 with READONLY fails on a missing file instead of creating one.
  db_ = detail::open_db(file_, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX);
  version_ = detail::check_schema(db_.get(), file_, 1);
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
  return load<PlantStateRow>(
      db_.get(),
      std::string(version_ >= 3 ? "SELECT step, t, x1, x2, x3, x4, x5, x6, u_prev1, u_prev2, u_prev3, ydes1, ydes2,"
                                  " ydes3, xt1, xt2, xt3, xt4, xt5, xt6, d1, d2, d3"
                                : "SELECT step, t, x1, x2, x3, x4, x5, x6, u_prev1, u_prev2, u_prev3, ydes1, ydes2,"
                                  " ydes3, x1, x2, x3, x4, x5, x6, 0.0, 0.0, 0.0") +
          times_columns(version_) + " FROM plant_state WHERE run_id = ?1 ORDER BY step",
      run_id, [](PlantStateRow& r, const Stmt& s) {
        r.step = s.col_int(0);
        r.t = s.col_double(1);
        int c = read_array(s, 2, r.x);
        c = read_array(s, c, r.u_prev);
        c = read_array(s, c, r.ydes);
        c = read_array(s, c, r.x_true);
        r.times = read_times(s, read_array(s, c, r.disturbance));
      });
}

std::vector<MembershipRow> RunReader::membership(std::string_view run_id) const {
  return load<MembershipRow>(
      db_.get(),
      "SELECT step, theta1, theta2, mu1, mu2, mu3, mu4, outside" + times_columns(version_) +
          " FROM membership WHERE run_id = ?1 ORDER BY step",
      run_id, [](MembershipRow& r, const Stmt& s) {
        r.step = s.col_int(0);
        r.theta1 = s.col_double(1);
        r.theta2 = s.col_double(2);
        read_array(s, 3, r.mu);
        r.outside = s.col_int(7) != 0;
        r.times = read_times(s, 8);
      });
}

std::vector<LocalControlRow> RunReader::local_control(std::string_view run_id) const {
  return load<LocalControlRow>(
      db_.get(),
      "SELECT step, region, controller_id, u1, u2, u3, du1, du2, du3, status, iterations, solve_us" +
          times_columns(version_) + " FROM local_control WHERE run_id = ?1 ORDER BY step, region, controller_id",
      run_id, [](LocalControlRow& r, const Stmt& s) {
        r.step = s.col_int(0);
        r.region = static_cast<int>(s.col_int(1));
        r.controller_id = s.col_text(2);
        read_array(s, read_array(s, 3, r.u), r.du);
        r.status = static_cast<int>(s.col_int(9));
        r.iterations = static_cast<int>(s.col_int(10));
        r.solve_us = s.col_double(11);
        r.times = read_times(s, 12);
      });
}

std::vector<CommandRow> RunReader::commands(std::string_view run_id) const {
  return load<CommandRow>(db_.get(),
                          "SELECT step, u1, u2, u3, regions_mask, degraded" + times_columns(version_) +
                              " FROM command WHERE run_id = ?1 ORDER BY step",
                          run_id, [](CommandRow& r, const Stmt& s) {
                            r.step = s.col_int(0);
                            read_array(s, 1, r.u);
                            r.regions_mask = s.col_int(4);
                            r.degraded = s.col_int(5) != 0;
                            r.times = read_times(s, 6);
                          });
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
