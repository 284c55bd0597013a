#include "model/checks.hpp"

#include <charconv>
#include <cmath>
#include <map>
#include <random>
#include <stdexcept>

#include "model/fail.hpp"
#include "model/limits.hpp"

namespace tsmpc::model::checks {

namespace {

constexpr double kTolerance = 1e-9;  // relative to 1 + |value|: the T-S model's exactness bound (docs/models.md)
constexpr int kShapePoints = 64;     // points for the premise and output checks
constexpr int kDrawsPerPoint = 100;  // the exactness check gives up after points * this draws

using detail::fail;

bool within(double v, double tol_of) { return std::abs(v) <= kTolerance * (1.0 + std::abs(tol_of)); }

void count(std::size_t n, int lo, int hi, const char* key, const char* what) {
  if (static_cast<long>(n) < lo || static_cast<long>(n) > hi)
    fail(key, std::to_string(n) + " " + what + ", expected " + std::to_string(lo) + " to " + std::to_string(hi) +
                  " (model/limits.hpp)");
}

void finite(double v, const std::string& key) {
  if (!std::isfinite(v)) fail(key, "must be a finite number, got " + number(v));
}

void range(double min, double max, const std::string& key) {
  finite(min, key + ".min");
  finite(max, key + ".max");
  if (!(min < max)) fail(key, "min " + number(min) + " must be < max " + number(max));
}

// Names share one space (states, inputs, parameters, premises), except the outputs' own.
class NameSpace {
 public:
  void add(const std::string& name, const std::string& key, const char* kind) {
    check_name(name, key);
    const auto [it, fresh] = seen_.emplace(name, std::string(kind));
    if (!fresh) fail(key, "'" + name + "' is already the name of " + it->second);
  }

 private:
  std::map<std::string, std::string> seen_;
};

// Names and units travel in the run's description (RunInfo's channels, idl/tsmpc.idl).
void short_text(const std::string& text, const std::string& key, std::size_t limit) {
  if (text.size() > limit)
    fail(key, "'" + text + "' has " + std::to_string(text.size()) + " characters, at most " + std::to_string(limit) +
                  " (model/limits.hpp)");
}

template <class T>
void add_names(NameSpace& ns, const std::vector<T>& items, const char* list, const char* kind) {
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string key = std::string(list) + "[" + std::to_string(i) + "]";
    ns.add(items[i].name, key + ".name", kind);
    short_text(items[i].name, key + ".name", kMaxNameLength);
    if constexpr (requires { items[i].unit; }) short_text(items[i].unit, key + ".unit", kMaxNameLength);
  }
}

void validate_names(const ModelDescription& d) {
  short_text(d.name, "name", 64);
  NameSpace ns, outputs;
  add_names(ns, d.states, "states", "a state");
  add_names(ns, d.inputs, "inputs", "an input");
  add_names(ns, d.parameters, "parameters", "a parameter");
  add_names(ns, d.premises, "premises", "a premise");
  add_names(outputs, d.outputs, "outputs", "an output");
}

void validate_matrix(const std::vector<std::vector<std::string>>& m, const std::string& key, std::size_t rows,
                     std::size_t cols, const char* per_col) {
  if (m.size() != rows)
    fail(key, std::to_string(m.size()) + " rows, expected " + std::to_string(rows) + " (one per state)");
  for (std::size_t r = 0; r < rows; ++r)
    if (m[r].size() != cols)
      fail(key + "[" + std::to_string(r) + "]",
           std::to_string(m[r].size()) + " entries, expected " + std::to_string(cols) + " (one per " + per_col + ")");
}

void validate_numbers(const ModelDescription& d) {
  for (const auto& s : d.states) range(s.min, s.max, "states." + s.name);
  for (const auto& p : d.premises) range(p.min, p.max, "premises." + p.name);
  for (const auto& p : d.parameters) finite(p.value, "parameters." + p.name);
}

std::vector<Eigen::VectorXd> sample_states(const ModelDescription& d, std::mt19937_64& rng, int n) {
  std::vector<Eigen::VectorXd> xs(n, Eigen::VectorXd(d.states.size()));
  for (auto& x : xs)
    for (std::size_t i = 0; i < d.states.size(); ++i)
      x[i] = std::uniform_real_distribution<double>(d.states[i].min, d.states[i].max)(rng);
  return xs;
}

std::string state_name(const ModelDescription& d, Eigen::Index i) { return d.states[static_cast<std::size_t>(i)].name; }

Eigen::VectorXd input_bound(const Eigen::VectorXd& given, std::size_t nu, double def, const char* key) {
  if (given.size() == 0) return Eigen::VectorXd::Constant(static_cast<Eigen::Index>(nu), def);
  if (static_cast<std::size_t>(given.size()) != nu)
    fail(key, std::to_string(given.size()) + " entries for " + std::to_string(nu) + " inputs");
  for (Eigen::Index i = 0; i < given.size(); ++i) finite(given[i], std::string(key) + "[" + std::to_string(i) + "]");
  return given;
}

bool inside(const Eigen::VectorXd& z, const ModelDescription& d) {
  for (std::size_t i = 0; i < d.premises.size(); ++i)
    if (!(z[i] >= d.premises[i].min && z[i] <= d.premises[i].max)) return false;
  return true;
}

void exact_rows(const Eigen::VectorXd& lpv, const Eigen::VectorXd& f, const Eigen::VectorXd& x,
                const Eigen::VectorXd& u, const ModelDescription& d) {
  const std::string at = " at x = " + vector(x) + ", u = " + vector(u);
  for (Eigen::Index i = 0; i < f.size(); ++i) {
    if (!std::isfinite(f[i])) fail("dynamics." + state_name(d, i), "f = " + number(f[i]) + at);
    if (!within(lpv[i] - f[i], f[i]))
      fail("quasi_lpv", "row " + std::to_string(i) + " (dynamics." + state_name(d, i) + ") is not exact" + at +
                            ": A(z(x)) x + B(z(x)) u = " + number(lpv[i]) + ", f(x, u) = " + number(f[i]));
  }
}

}  // namespace

std::string number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string vector(const Eigen::Ref<const Eigen::VectorXd>& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number(v[i]);
  return s + "]";
}

void validate(const ModelDescription& d) {
  if (d.name.empty()) fail("name", "missing (the model's name)");
  count(d.states.size(), 1, kMaxStates, "states", "states");
  count(d.inputs.size(), 1, kMaxInputs, "inputs", "inputs");
  count(d.outputs.size(), 1, kMaxOutputs, "outputs", "outputs");
  count(d.premises.size(), 0, kMaxPremises, "premises", "premises");
  validate_names(d);
  validate_numbers(d);
  if (d.dynamics.size() != d.states.size())
    fail("dynamics", std::to_string(d.dynamics.size()) + " entries for " + std::to_string(d.states.size()) + " states");
  validate_matrix(d.A, "quasi_lpv.A", d.states.size(), d.states.size(), "state");
  validate_matrix(d.B, "quasi_lpv.B", d.states.size(), d.inputs.size(), "input");
}

void premises_vary(const Program& prog, const ModelDescription& d, const CheckOptions& o) {
  std::mt19937_64 rng(o.seed);
  const auto xs = sample_states(d, rng, kShapePoints);
  Eigen::MatrixXd z(d.premises.size(), xs.size());
  for (std::size_t k = 0; k < xs.size(); ++k) prog.premises(xs[k], z.col(static_cast<Eigen::Index>(k)));
  for (std::size_t i = 0; i < d.premises.size(); ++i) {
    const auto row = z.row(static_cast<Eigen::Index>(i));
    if (row.minCoeff() == row.maxCoeff())
      fail("premises." + d.premises[i].name + ".expr",
           "does not depend on the states (" + number(row[0]) + " at " + std::to_string(kShapePoints) +
               " points of the states' ranges)");
  }
}

Eigen::MatrixXd output_matrix(const Program& prog, const ModelDescription& d, const CheckOptions& o) {
  const auto nx = static_cast<Eigen::Index>(d.states.size()), ny = static_cast<Eigen::Index>(d.outputs.size());
  Eigen::VectorXd y0(ny), y(ny);
  prog.outputs(Eigen::VectorXd::Zero(nx), y0);
  for (Eigen::Index i = 0; i < ny; ++i)
    if (!within(y0[i], 0.0))
      fail("outputs." + d.outputs[i].name + ".expr", "y(0) = " + number(y0[i]) + ": an offset or not finite (y = C x)");
  Eigen::MatrixXd C(ny, nx);
  for (Eigen::Index j = 0; j < nx; ++j) prog.outputs(Eigen::VectorXd::Unit(nx, j), C.col(j));
  std::mt19937_64 rng(o.seed);
  for (const auto& x : sample_states(d, rng, kShapePoints)) {
    prog.outputs(x, y);
    const Eigen::VectorXd cx = C * x;
    for (Eigen::Index i = 0; i < ny; ++i)
      if (!within(cx[i] - y[i], y[i]))
        fail("outputs." + d.outputs[i].name + ".expr",
             "not linear in the states: at x = " + vector(x) + " it is " + number(y[i]) + " but C x = " +
                 number(cx[i]) + " (C read off at the unit vectors: " + vector(C.row(i).transpose()) + ")");
  }
  return C;
}

void vertices_finite(const std::vector<Vertex>& v) {
  for (std::size_t j = 0; j < v.size(); ++j) {
    const std::string at = " at vertex " + std::to_string(j) + " (z = " + vector(v[j].z) + ")";
    if (!v[j].A.allFinite()) fail("quasi_lpv.A", "not finite" + at);
    if (!v[j].B.allFinite()) fail("quasi_lpv.B", "not finite" + at);
  }
}

void exactness(const Program& prog, const ModelDescription& d, const CheckOptions& o) {
  const std::size_t nx = d.states.size(), nu = d.inputs.size();
  const Eigen::VectorXd lo = input_bound(o.u_min, nu, -1.0, "input bounds: u_min");
  const Eigen::VectorXd hi = input_bound(o.u_max, nu, 1.0, "input bounds: u_max");
  for (std::size_t i = 0; i < nu; ++i)
    if (!(lo[i] <= hi[i])) fail("input bounds: u_min", "input " + d.inputs[i].name + ": " + number(lo[i]) + " > u_max " + number(hi[i]));
  std::mt19937_64 rng(o.seed);
  Eigen::VectorXd z(d.premises.size()), u(nu), f(nx);
  Eigen::MatrixXd A(nx, nx), B(nx, nu);
  int accepted = 0;
  const long draws = static_cast<long>(o.points) * kDrawsPerPoint;
  for (long k = 0; k < draws && accepted < o.points; ++k) {
    const Eigen::VectorXd x = sample_states(d, rng, 1)[0];
    prog.premises(x, z);
    if (!inside(z, d)) continue;
    for (std::size_t i = 0; i < nu; ++i) u[i] = std::uniform_real_distribution<double>(lo[i], hi[i])(rng);
    prog.rhs(x, u, f);
    prog.state_matrix(z, A);
    prog.input_matrix(z, B);
    exact_rows(A * x + B * u, f, x, u, d);
    ++accepted;
  }
  if (accepted < o.points)
    fail("premises", "only " + std::to_string(accepted) + " of " + std::to_string(draws) +
                         " points drawn in the states' ranges have every premise inside its [min, max]; the exactness "
                         "check needs " + std::to_string(o.points) + " (do the sectors cover the states' ranges?)");
}

}  // namespace tsmpc::model::checks
