#include "mcap/run_samples.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include <tsmpc/dds/topics.hpp>

#include "loop/arrays.hpp"
#include "loop/run_model.hpp"
#include "recording/run_config.hpp"

namespace tsmpc::mcap {

namespace {


// Bounded IDL strings: a value beyond the bound cannot be a sample (the recorder got it from
// one); it is left out with a reason rather than cut.
struct Bounds {
  std::vector<std::string>& left_out;
  bool fits(const std::string& value, std::size_t bound, const std::string& what) {
    if (value.size() <= bound) return true;
    left_out.push_back(what + ": " + std::to_string(value.size()) + " bytes, beyond its IDL bound of " +
                       std::to_string(bound));
    return false;
  }
};

// A recorded array into a message's: a sequence takes it whole, a fixed-size array only a row of
// its size (else the row is left out, `what` naming table, step and column).
template <class Field>
bool copy_array(Field& field, const std::vector<double>& v, const std::string& what,
                std::vector<std::string>& left_out) {
  if constexpr (requires { field.assign(v.begin(), v.end()); }) {
    field.assign(v.begin(), v.end());
  } else {
    if (v.size() != field.size()) {
      left_out.push_back(what + ": " + std::to_string(v.size()) + " values where the message holds " +
                         std::to_string(field.size()));
      return false;
    }
    std::copy(v.begin(), v.end(), field.begin());
  }
  return true;
}

std::optional<msg::RunEventKind> event_kind(const std::string& name) {
  for (int k = 0; k <= static_cast<int>(dds::kLastRunEventKind); ++k) {
    const auto kind = static_cast<msg::RunEventKind>(k);
    if (name == dds::to_string(kind)) return kind;
  }
  return std::nullopt;
}

std::optional<msg::Method> method(const std::string& name) {
  for (auto m : {msg::Method::METHOD_ANALYTICAL, msg::Method::METHOD_METAHEURISTIC, msg::Method::METHOD_MANUAL})
    if (name == dds::to_string(m)) return m;
  return std::nullopt;
}

}  // namespace

std::optional<std::int64_t> parse_utc_ns(const std::string& iso) {
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0, used = 0;
  if (std::sscanf(iso.c_str(), "%4d-%2d-%2dT%2d:%2d:%2d%n", &y, &mo, &d, &h, &mi, &s, &used) != 6) return std::nullopt;
  std::int64_t frac_ns = 0;
  std::size_t i = static_cast<std::size_t>(used);
  if (i < iso.size() && iso[i] == '.') {
    std::int64_t scale = 100000000;
    for (++i; i < iso.size() && iso[i] >= '0' && iso[i] <= '9'; ++i, scale /= 10) frac_ns += (iso[i] - '0') * scale;
  }
  if (i + 1 != iso.size() || iso[i] != 'Z') return std::nullopt;
  if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 60) return std::nullopt;
  std::tm tm{};
  tm.tm_year = y - 1900;
  tm.tm_mon = mo - 1;
  tm.tm_mday = d;
  tm.tm_hour = h;
  tm.tm_min = mi;
  tm.tm_sec = s;
  return static_cast<std::int64_t>(timegm(&tm)) * 1000000000 + frac_ns;
}

namespace {

// Builds the samples of one run, table by table; what cannot be a sample goes to out.left_out.
class SampleBuilder {
 public:
  SampleBuilder(RunSamples& out, const std::string& where, const std::string& run_id, std::int64_t base_ns,
                const std::vector<recording::PlantStateRow>& states)
      : out_(out), bounds_{out.left_out}, where_(where), run_id_(run_id), base_ns_(base_ns) {
    for (const auto& s : states)
      if (s.times) state_ns_[s.step] = s.times->recv_ns;
  }

  // Returns (region, controller id) -> ownership strength.
  std::map<std::pair<int, std::string>, int> controller_configs(const std::vector<recording::ControllerConfigRow>& rows,
                                                                bool id_fits);
  // y = C x of each recorded (measured) x, as the plant published it.
  void plant_states(const std::vector<recording::PlantStateRow>& states, const Eigen::MatrixXd& C);
  void memberships(const std::vector<recording::MembershipRow>& rows);
  void local_controls(const std::vector<recording::LocalControlRow>& rows,
                      const std::map<std::pair<int, std::string>, int>& strength);
  void commands(const std::vector<recording::CommandRow>& rows);
  void events(const std::vector<recording::EventRow>& rows);
  Bounds& bounds() { return bounds_; }

 private:
  std::int64_t ts_ns(std::int64_t steps) const { return static_cast<std::int64_t>(std::llround(steps * out_.ts * 1e9)); }
  // The time of a step: its recorded plant state's, else the nearest earlier one's plus the
  // steps since, else started_at + step * Ts.
  std::int64_t step_ns(std::int64_t step) const {
    auto it = state_ns_.upper_bound(step);
    if (it != state_ns_.begin()) {
      --it;
      return it->second + ts_ns(step - it->first);
    }
    return base_ns_ + ts_ns(step);
  }
  // Column `column` of the row of `table` at `step` into `field`; false (left out) when it cannot.
  template <class Field>
  bool copy(Field& field, const std::vector<double>& v, const char* table, std::int64_t step, const char* column) {
    return copy_array(field, v, where_ + " " + table + " step " + std::to_string(step) + " " + column, out_.left_out);
  }
  void add(const std::optional<recording::SampleTimes>& t, std::int64_t step, const char* topic, Sample sample) {
    TimedSample ts;
    ts.recorded = t.has_value();
    ts.log_ns = t ? t->recv_ns : step_ns(step);
    ts.publish_ns = t ? t->src_ns : ts.log_ns;
    ts.topic = topic;
    ts.sample = std::move(sample);
    out_.recorded += ts.recorded;
    out_.samples.push_back(std::move(ts));
  }
  bool step32(std::int64_t step, const std::string& table) {
    if (step < 0 || step > UINT32_MAX) {
      out_.left_out.push_back(where_ + " " + table + " step " + std::to_string(step) + ": outside unsigned long");
      return false;
    }
    return true;
  }

  RunSamples& out_;
  Bounds bounds_;
  const std::string& where_;
  const std::string& run_id_;
  std::int64_t base_ns_;
  std::map<std::int64_t, std::int64_t> state_ns_;  // step -> the recorder's receive time of its state
};

std::map<std::pair<int, std::string>, int> SampleBuilder::controller_configs(
    const std::vector<recording::ControllerConfigRow>& rows, bool id_fits) {
  std::map<std::pair<int, std::string>, int> strength;
  for (const auto& c : rows) {
    strength[{c.region, c.controller_id}] = c.strength;
    const auto m = method(c.method);
    const std::string what = where_ + " controller_config region " + std::to_string(c.region) + " " + c.controller_id;
    if (!m) {
      out_.left_out.push_back(what + ": method '" + c.method + "' is no Method");
      continue;
    }
    const auto lambda = nlohmann::json::parse(c.lambda_json, nullptr, false);
    if (!lambda.is_array() || lambda.size() > 256 ||
        !std::all_of(lambda.begin(), lambda.end(), [](const auto& v) { return v.is_number(); })) {
      out_.left_out.push_back(what + ": lambda_json is not an array of at most 256 numbers");
      continue;
    }
    if (!id_fits || !bounds_.fits(c.controller_id, 64, what + " controller_id")) continue;
    if (c.region < 0 || c.region > 255 || c.nc < 0 || c.nc > 65535 || c.np < 0 || c.np > 65535) {
      out_.left_out.push_back(what + ": region, nc or np out of the IDL type's range");
      continue;
    }
    msg::ControllerConfig m_;
    m_.region(static_cast<std::uint8_t>(c.region));
    m_.controller_id(c.controller_id);
    m_.run_id(run_id_);
    m_.method(*m);
    m_.nc(static_cast<std::uint16_t>(c.nc));
    m_.np(static_cast<std::uint16_t>(c.np));
    m_.ts(out_.ts);
    m_.lambda(lambda.get<std::vector<double>>());
    m_.strength(c.strength);
    add(std::nullopt, c.received_step, dds::topic::controller_config, std::move(m_));
  }
  return strength;
}

void SampleBuilder::plant_states(const std::vector<recording::PlantStateRow>& states, const Eigen::MatrixXd& C) {
  std::map<std::int64_t, const std::vector<double>*> x_of;
  for (const auto& s : states) x_of[s.step] = &s.x;
  constexpr const char* t = "plant_state";
  for (const auto& s : states) {
    if (!step32(s.step, t)) continue;
    msg::PlantState m;
    m.run_id(run_id_);
    m.step(static_cast<std::uint32_t>(s.step));
    m.t(s.t);
    // x_prev is not recorded: it is the state published one step before (x(0) at step 0).
    const auto prev = x_of.find(s.step - 1);
    if (!copy(m.x(), s.x, t, s.step, "x") || !copy(m.x_prev(), prev != x_of.end() ? *prev->second : s.x, t, s.step, "x") ||
        !copy(m.u_prev(), s.u_prev, t, s.step, "u_prev") || !copy(m.y_des(), s.ydes, t, s.step, "ydes") ||
        !copy(m.x_true(), s.x_true, t, s.step, "x_true") || !copy(m.disturbance(), s.disturbance, t, s.step, "d"))
      continue;
    loop::outputs_of(C, m.x(), m.y());
    add(s.times, s.step, dds::topic::plant_state, std::move(m));
  }
}

void SampleBuilder::memberships(const std::vector<recording::MembershipRow>& rows) {
  for (const auto& r : rows) {
    if (!step32(r.step, "membership")) continue;
    msg::Membership m;
    m.run_id(run_id_);
    m.step(static_cast<std::uint32_t>(r.step));
    if (!copy(m.theta(), r.theta, "membership", r.step, "theta") || !copy(m.mu(), r.mu, "membership", r.step, "mu"))
      continue;
    m.outside(r.outside);
    add(r.times, r.step, dds::topic::membership, std::move(m));
  }
}

void SampleBuilder::local_controls(const std::vector<recording::LocalControlRow>& rows,
                                   const std::map<std::pair<int, std::string>, int>& strength) {
  for (const auto& r : rows) {
    const std::string what =
        where_ + " local_control step " + std::to_string(r.step) + " region " + std::to_string(r.region);
    if (!step32(r.step, "local_control") || !bounds_.fits(r.controller_id, 64, what + " controller_id")) continue;
    if (r.region < 0 || r.region > 255 || r.iterations < 0) {
      out_.left_out.push_back(what + ": region or iterations out of the IDL type's range");
      continue;
    }
    msg::LocalControl m;
    m.region(static_cast<std::uint8_t>(r.region));
    m.run_id(run_id_);
    m.step(static_cast<std::uint32_t>(r.step));
    if (!copy(m.u(), r.u, "local_control", r.step, "u") || !copy(m.du(), r.du, "local_control", r.step, "du")) continue;
    m.qp_status(r.status);
    m.iterations(static_cast<std::uint32_t>(r.iterations));
    m.solve_us(r.solve_us);
    m.controller_id(r.controller_id);
    // Not recorded per sample: the strength its controller announced.
    const auto st = strength.find({r.region, r.controller_id});
    m.strength(st != strength.end() ? st->second : 0);
    add(r.times, r.step, dds::topic::local_control, std::move(m));
  }
}

void SampleBuilder::commands(const std::vector<recording::CommandRow>& rows) {
  for (const auto& r : rows) {
    if (!step32(r.step, "command")) continue;
    msg::Command m;
    m.run_id(run_id_);
    m.step(static_cast<std::uint32_t>(r.step));
    if (!copy(m.u(), r.u, "command", r.step, "u")) continue;
    m.regions_mask(static_cast<std::uint64_t>(r.regions_mask));  // the stored 64-bit pattern
    m.degraded(r.degraded);
    add(r.times, r.step, dds::topic::command, std::move(m));
  }
}

void SampleBuilder::events(const std::vector<recording::EventRow>& rows) {
  for (const auto& e : rows) {
    const std::string what = where_ + " event '" + e.kind + "' step " + std::to_string(e.step);
    const auto kind = event_kind(e.kind);
    if (!kind) {
      out_.left_out.push_back(what + ": '" + e.kind + "' is no RunEventKind (written by " + e.source + ", not a sample)");
      continue;
    }
    if (!step32(e.step, "events") || !bounds_.fits(e.source, 32, what + " source") ||
        !bounds_.fits(e.text, 512, what + " text"))
      continue;
    msg::RunEvent m;
    m.run_id(run_id_);
    m.step(static_cast<std::uint32_t>(e.step));
    m.kind(*kind);
    m.source(e.source);
    m.text(e.text);
    if (e.change) {
      if (!bounds_.fits(e.change->from, 64, what + " from_controller") ||
          !bounds_.fits(e.change->to, 64, what + " to_controller"))
        continue;
      m.region(static_cast<std::uint8_t>(e.change->region));
      m.from_controller(e.change->from);
      m.to_controller(e.change->to);
      m.strength(e.change->strength);
    }
    add(e.times, e.step, dds::is_diagnostic(*kind) ? dds::topic::run_diagnostic : dds::topic::run_event, std::move(m));
  }
}

}  // namespace

RunSamples run_samples(const recording::RunReader& reader, const std::string& run_id) {
  const std::string where = reader.file().string() + ": run " + run_id;
  const auto run = reader.find_run(run_id);
  if (!run) throw std::runtime_error(where + " is not in the database");
  const auto base = parse_utc_ns(run->started_at);
  if (!base) throw std::runtime_error(where + ": started_at '" + run->started_at + "' is not an ISO 8601 UTC time");
  const auto states = reader.plant_state(run_id);
  const auto config = recording::RunConfig::from_json(run->config_json);
  const auto model = loop::recorded_model(run->config_json, where);

  RunSamples out;
  if (config && config->ts && *config->ts > 0) {
    out.ts = *config->ts;
  } else if (states.size() >= 2 && states.back().step > states.front().step) {
    out.ts = (states.back().t - states.front().t) / static_cast<double>(states.back().step - states.front().step);
  }
  if (!(out.ts > 0) || !std::isfinite(out.ts))
    throw std::runtime_error(where + ": no sample time (no ts in its configuration, fewer than two plant states)");

  SampleBuilder b(out, where, run_id, *base, states);
  Bounds& bounds = b.bounds();
  const bool id_fits = bounds.fits(run_id, 64, where + " run_id");
  const auto strength = b.controller_configs(reader.controller_configs(run_id), id_fits);
  if (id_fits) {
    b.plant_states(states, model->C());
    b.memberships(reader.membership(run_id));
    b.local_controls(reader.local_control(run_id), strength);
    b.commands(reader.commands(run_id));
    b.events(reader.events(run_id));
  }
  std::stable_sort(out.samples.begin(), out.samples.end(),
                   [](const TimedSample& a, const TimedSample& b) { return a.log_ns < b.log_ns; });

  auto& info = out.info;
  if (id_fits) info.run_id(run_id);
  if (bounds.fits(run->mode, 32, where + " mode")) info.mode(run->mode);
  if (bounds.fits(run->scenario, 128, where + " scenario")) info.scenario(run->scenario);
  const std::int64_t steps = config && config->steps ? *config->steps : static_cast<std::int64_t>(states.size());
  if (steps < 0 || steps > UINT32_MAX) throw std::runtime_error(where + ": steps " + std::to_string(steps) + " out of range");
  info.steps(static_cast<std::uint32_t>(steps));
  info.ts(out.ts);
  info.period(config && config->period ? *config->period : 0.0);
  if (bounds.fits(run->started_at, 32, where + " started_at")) info.started_at(run->started_at);
  if (bounds.fits(run->config_json, recording::kRunInfoConfigJsonLimit, where + " config_json")) info.config_json(run->config_json);
  loop::describe(*model, info);
  out.info_ns = out.samples.empty() ? *base : std::min(*base, out.samples.front().log_ns);
  return out;
}

}  // namespace tsmpc::mcap
