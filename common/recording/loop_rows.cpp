// The loop tables' rows (plant_state, membership, local_control, command): their arrays' JSON
// text, the checks a row passes before it is recorded, the inserts, and the readers of every
// schema version.
#include <charconv>
#include <cmath>
#include <initializer_list>

#include "recording/sqlite_util.hpp"

namespace tsmpc::recording::detail {

namespace {

// RunShape::sizes indexes: the arrays that share a size share one (x_true x's, d u_prev's,
// du u's).
enum Key { kX, kInputs, kOutputs, kTheta, kMu, kLocalU, kCommandU };

std::string where(std::string_view table, std::string_view column, std::int64_t step) {
  return std::string(table) + "." + std::string(column) + " at step " + std::to_string(step);
}

// Why `n` values do not fit array `key` of a run of `shape`; nullopt (and the size recorded for
// the run when it is its first) when they do.
std::optional<std::string> fit(RunShape& shape, Key key, std::size_t n) {
  auto& want = shape.sizes[key];
  if (!want) want = n;
  if (*want == n) return std::nullopt;
  return std::to_string(n) + " values where the run's rows have " + std::to_string(*want);
}

struct Column {
  const char* name;
  Key key;
  const std::vector<double>& v;
};

std::optional<std::string> check_columns(RunShape& shape, const char* table, std::int64_t step,
                                         std::initializer_list<Column> columns) {
  RunShape next = shape;  // a refused row sets no size
  for (const auto& c : columns) {
    for (const double v : c.v)
      if (!std::isfinite(v))
        return where(table, c.name, step) + ": non-finite value " + std::to_string(v) +
               " (the loop records only finite values)";
    if (auto why = fit(next, c.key, c.v.size())) return where(table, c.name, step) + ": " + *why;
  }
  shape = next;
  return std::nullopt;
}

}  // namespace

void append_json_array(std::string& out, std::span<const double> v) {
  out += '[';
  char buf[32];  // a double's shortest round-trip form takes at most 24
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) out += ',';
    const auto res = std::to_chars(buf, buf + sizeof buf, v[i]);
    out.append(buf, res.ptr);
  }
  out += ']';
}

bool parse_json_array(std::string_view t, std::vector<double>& out) {
  out.clear();
  const auto skip_ws = [&](std::size_t i) {
    while (i < t.size() && (t[i] == ' ' || t[i] == '\t' || t[i] == '\n' || t[i] == '\r')) ++i;
    return i;
  };
  std::size_t i = skip_ws(0);
  if (i == t.size() || t[i] != '[') return false;
  i = skip_ws(i + 1);
  if (i < t.size() && t[i] == ']') return skip_ws(i + 1) == t.size();
  for (;;) {
    // A JSON number starts with '-' or a digit; from_chars alone would also take inf and nan.
    const std::size_t digit = i < t.size() && t[i] == '-' ? i + 1 : i;
    if (digit >= t.size() || t[digit] < '0' || t[digit] > '9') return false;
    double v = 0;
    const auto [end, ec] = std::from_chars(t.data() + i, t.data() + t.size(), v);
    if (ec != std::errc{}) return false;  // beyond a double's range
    out.push_back(v);
    i = skip_ws(static_cast<std::size_t>(end - t.data()));
    if (i == t.size()) return false;
    if (t[i] == ']') return skip_ws(i + 1) == t.size();
    if (t[i] != ',') return false;
    i = skip_ws(i + 1);
  }
}

std::optional<std::string> check_row(RunShape& shape, const Item& item) {
  if (const auto* r = std::get_if<PlantStateRow>(&item))
    return check_columns(shape, "plant_state", r->step,
                         {{"x", kX, r->x}, {"u_prev", kInputs, r->u_prev}, {"ydes", kOutputs, r->ydes},
                          {"x_true", kX, r->x_true}, {"d", kInputs, r->disturbance}});
  if (const auto* r = std::get_if<MembershipRow>(&item))
    return check_columns(shape, "membership", r->step, {{"theta", kTheta, r->theta}, {"mu", kMu, r->mu}});
  if (const auto* r = std::get_if<LocalControlRow>(&item))
    return check_columns(shape, "local_control", r->step, {{"u", kLocalU, r->u}, {"du", kLocalU, r->du}});
  if (const auto* r = std::get_if<CommandRow>(&item))
    return check_columns(shape, "command", r->step, {{"u", kCommandU, r->u}});
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// Inserts.

namespace {

// recv_ns, src_ns at `first`, first + 1; NULL when the row has no times.
void bind_times(Stmt& s, int first, const std::optional<SampleTimes>& t) {
  if (t) {
    s.bind(first, t->recv_ns).bind(first + 1, t->src_ns);
  } else {
    s.bind_null(first).bind_null(first + 1);
  }
}

}  // namespace

LoopInserts::LoopInserts(sqlite3* db)
    : plant_(db, "INSERT INTO plant_state VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)"),
      membership_(db, "INSERT INTO membership VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7)"),
      local_(db, "INSERT INTO local_control VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)"),
      command_(db, "INSERT INTO command VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7)") {
  for (auto& b : text_) b.reserve(1024);  // 32 values of at most 25 characters
}

void LoopInserts::bind_array(Stmt& s, int i, std::span<const double> v) {
  auto& text = text_[static_cast<std::size_t>(i - kFirstArray)];
  text.clear();
  append_json_array(text, v);
  s.bind_static(i, text);
}

void LoopInserts::insert(std::string_view run_id, const PlantStateRow& r) {
  auto& q = plant_;
  q.bind(1, run_id).bind(2, r.step).bind(3, r.t);
  bind_array(q, 4, r.x);
  bind_array(q, 5, r.u_prev);
  bind_array(q, 6, r.ydes);
  bind_array(q, 7, r.x_true);
  bind_array(q, 8, r.disturbance);
  bind_times(q, 9, r.times);
  q.run();
}

void LoopInserts::insert(std::string_view run_id, const MembershipRow& r) {
  auto& q = membership_;
  q.bind(1, run_id).bind(2, r.step);
  bind_array(q, 3, r.theta);
  bind_array(q, 4, r.mu);
  q.bind(5, r.outside);
  bind_times(q, 6, r.times);
  q.run();
}

void LoopInserts::insert(std::string_view run_id, const LocalControlRow& r) {
  auto& q = local_;
  q.bind(1, run_id).bind(2, r.step).bind(3, r.region).bind(4, r.controller_id);
  bind_array(q, 5, r.u);
  bind_array(q, 6, r.du);
  q.bind(7, r.status).bind(8, r.iterations).bind(9, r.solve_us);
  bind_times(q, 10, r.times);
  q.run();
}

void LoopInserts::insert(std::string_view run_id, const CommandRow& r) {
  auto& q = command_;
  q.bind(1, run_id).bind(2, r.step);
  bind_array(q, 3, r.u);
  q.bind(4, r.regions_mask).bind(5, r.degraded);
  bind_times(q, 6, r.times);
  q.run();
}

// ---------------------------------------------------------------------------------------------
// Readers.

std::optional<SampleTimes> read_times(const Stmt& s, int c) {
  if (s.col_null(c) || s.col_null(c + 1)) return std::nullopt;
  return SampleTimes{s.col_int(c), s.col_int(c + 1)};
}

std::string times_columns(int version) { return version >= 3 ? ", recv_ns, src_ns" : ", NULL, NULL"; }

std::string numbered(std::string_view prefix, int n) {
  std::string s;
  for (int i = 1; i <= n; ++i) s += (i > 1 ? ", " : "") + std::string(prefix) + std::to_string(i);
  return s;
}

namespace {

// The arrays of one table of one run: the columns of a version 4 file parsed and checked, the
// fixed columns of an older one copied.
class ArrayColumns {
 public:
  ArrayColumns(const LoopSource& src, std::string_view table) : src_(src), table_(table) {}
  bool json() const { return src_.version >= 4; }

  // Column c of `s` (version 4) as array `name` of the row of `step`.
  void read(const Stmt& s, int c, const char* name, Key key, std::int64_t step, std::vector<double>& v) {
    const std::string_view text = s.col_view(c);
    if (!parse_json_array(text, v))
      fail(name, step,
           "not a JSON array of numbers: '" + std::string(text.substr(0, 60)) + (text.size() > 60 ? "...'" : "'"));
    if (auto why = fit(shape_, key, v.size())) fail(name, step, *why);
  }
  // n fixed REAL columns from c on (older versions; NULL reads as 0); returns the next column.
  static int fixed(const Stmt& s, int c, int n, std::vector<double>& v) {
    v.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) v[static_cast<std::size_t>(i)] = s.col_double(c + i);
    return c + n;
  }

 private:
  [[noreturn]] void fail(const char* name, std::int64_t step, const std::string& why) const {
    throw std::runtime_error(src_.file.string() + ": " + where(table_, name, step) + ": " + why);
  }
  const LoopSource& src_;
  std::string table_;
  RunShape shape_;
};

template <typename Row, typename Fill>
std::vector<Row> load(const LoopSource& src, const std::string& sql, std::string_view run_id, Fill fill) {
  Stmt s(src.db, sql);
  s.bind(1, run_id);
  std::vector<Row> rows;
  while (s.step()) fill(rows.emplace_back(), s);
  return rows;
}

}  // namespace

std::vector<PlantStateRow> read_plant_state(const LoopSource& src, std::string_view run_id, std::string_view table) {
  ArrayColumns a(src, table);
  std::string cols = "step, t, x, u_prev, ydes, x_true, d";
  if (!a.json())  // the true state and the disturbance of a version 1 or 2 row: x and 0
    cols = "step, t, " + numbered("x", 6) + ", " + numbered("u_prev", 3) + ", " + numbered("ydes", 3) + ", " +
           (src.version >= 3 ? numbered("xt", 6) + ", " + numbered("d", 3) : numbered("x", 6) + ", 0.0, 0.0, 0.0");
  return load<PlantStateRow>(
      src, "SELECT " + cols + times_columns(src.version) + " FROM " + std::string(table) + " WHERE run_id = ?1 ORDER BY step",
      run_id, [&](PlantStateRow& r, const Stmt& s) {
        r.step = s.col_int(0);
        r.t = s.col_double(1);
        if (a.json()) {
          a.read(s, 2, "x", kX, r.step, r.x);
          a.read(s, 3, "u_prev", kInputs, r.step, r.u_prev);
          a.read(s, 4, "ydes", kOutputs, r.step, r.ydes);
          a.read(s, 5, "x_true", kX, r.step, r.x_true);
          a.read(s, 6, "d", kInputs, r.step, r.disturbance);
          r.times = read_times(s, 7);
          return;
        }
        int c = ArrayColumns::fixed(s, 2, 6, r.x);
        c = ArrayColumns::fixed(s, c, 3, r.u_prev);
        c = ArrayColumns::fixed(s, c, 3, r.ydes);
        c = ArrayColumns::fixed(s, c, 6, r.x_true);
        r.times = read_times(s, ArrayColumns::fixed(s, c, 3, r.disturbance));
      });
}

std::vector<MembershipRow> read_membership(const LoopSource& src, std::string_view run_id, std::string_view table) {
  ArrayColumns a(src, table);
  const std::string cols = a.json() ? "step, theta, mu" : "step, theta1, theta2, " + numbered("mu", 4);
  return load<MembershipRow>(
      src,
      "SELECT " + cols + ", outside" + times_columns(src.version) + " FROM " + std::string(table) +
          " WHERE run_id = ?1 ORDER BY step",
      run_id, [&](MembershipRow& r, const Stmt& s) {
        r.step = s.col_int(0);
        int c = 3;
        if (a.json()) {
          a.read(s, 1, "theta", kTheta, r.step, r.theta);
          a.read(s, 2, "mu", kMu, r.step, r.mu);
        } else {
          c = ArrayColumns::fixed(s, ArrayColumns::fixed(s, 1, 2, r.theta), 4, r.mu);
        }
        r.outside = s.col_int(c) != 0;
        r.times = read_times(s, c + 1);
      });
}

std::vector<LocalControlRow> read_local_control(const LoopSource& src, std::string_view run_id,
                                                std::string_view table) {
  ArrayColumns a(src, table);
  const std::string cols = a.json() ? "u, du" : numbered("u", 3) + ", " + numbered("du", 3);
  return load<LocalControlRow>(
      src,
      "SELECT step, region, controller_id, " + cols + ", status, iterations, solve_us" + times_columns(src.version) +
          " FROM " + std::string(table) + " WHERE run_id = ?1 ORDER BY step, region, controller_id",
      run_id, [&](LocalControlRow& r, const Stmt& s) {
        r.step = s.col_int(0);
        r.region = static_cast<int>(s.col_int(1));
        r.controller_id = s.col_text(2);
        int c = 5;
        if (a.json()) {
          a.read(s, 3, "u", kLocalU, r.step, r.u);
          a.read(s, 4, "du", kLocalU, r.step, r.du);
        } else {
          c = ArrayColumns::fixed(s, ArrayColumns::fixed(s, 3, 3, r.u), 3, r.du);
        }
        r.status = static_cast<int>(s.col_int(c));
        r.iterations = static_cast<int>(s.col_int(c + 1));
        r.solve_us = s.col_double(c + 2);
        r.times = read_times(s, c + 3);
      });
}

std::vector<CommandRow> read_commands(const LoopSource& src, std::string_view run_id, std::string_view table) {
  ArrayColumns a(src, table);
  const std::string cols = a.json() ? "u" : numbered("u", 3);
  return load<CommandRow>(src,
                          "SELECT step, " + cols + ", regions_mask, degraded" + times_columns(src.version) + " FROM " +
                              std::string(table) + " WHERE run_id = ?1 ORDER BY step",
                          run_id, [&](CommandRow& r, const Stmt& s) {
                            r.step = s.col_int(0);
                            int c = 2;
                            if (a.json())
                              a.read(s, 1, "u", kCommandU, r.step, r.u);
                            else
                              c = ArrayColumns::fixed(s, 1, 3, r.u);
                            r.regions_mask = s.col_int(c);
                            r.degraded = s.col_int(c + 1) != 0;
                            r.times = read_times(s, c + 2);
                          });
}

}  // namespace tsmpc::recording::detail
