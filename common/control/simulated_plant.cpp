#include "control/simulated_plant.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/cvode_session.hpp"
#include "control/noise.hpp"
#include "model/evaluator.hpp"
#include "model/model.hpp"

namespace tsmpc::control {

namespace {

// What acts on the vehicle over one piece of a sample: the command after the delay line, the torque
// held over the piece (gusts and the steps already on) and the sines, functions of time.
struct Forcing {
  const model::Evaluator* f = nullptr;
  double lag_s = 0.0;           // > 0: y[nx..nx+nu) is the actuator output
  InputVec u;                   // command reaching the actuator over the piece
  InputVec held;
  double t0 = 0.0;              // scenario time at the piece's local time 0
  std::vector<Disturbance> sines;
  std::vector<char> on;         // sines[i] has started by the piece's start (fixed over a piece, so
                                // an evaluation at a piece's end never sees the next piece's jump)

  static double sine(const Disturbance& s, double t) {
    return std::sin(2.0 * std::numbers::pi * s.frequency_hz * (t - s.t) + s.phase);
  }
  // The sines on at t (no allocation).
  void sine_torque(double t, InputVec& d) const {
    d.setZero(u.size());
    for (std::size_t i = 0; i < sines.size(); ++i)
      if (on[i]) d += sines[i].amplitude * sine(sines[i], t);
  }
  void switch_at(double t, double eps) {
    for (std::size_t i = 0; i < sines.size(); ++i) on[i] = sines[i].t <= t + eps;
  }
};

int forced_rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
  const auto* f = static_cast<const Forcing*>(user);
  const double* v = N_VGetArrayPointer(y);
  double* dv = N_VGetArrayPointer(ydot);
  const int nx = f->f->nx(), nu = f->f->nu();
  InputVec tau = f->lag_s > 0 ? InputVec(Eigen::Map<const Eigen::VectorXd>(v + nx, nu)) : f->u;
  InputVec sines;
  f->sine_torque(f->t0 + t, sines);
  tau += f->held + sines;
  Eigen::Map<Eigen::VectorXd> dx(dv, nx);
  f->f->rhs(Eigen::Map<const Eigen::VectorXd>(v, nx), tau, dx);
  if (f->lag_s > 0)
    Eigen::Map<Eigen::VectorXd>(dv + nx, nu) = (f->u - Eigen::Map<const Eigen::VectorXd>(v + nx, nu)) / f->lag_s;
  return 0;
}

}  // namespace

struct SimulatedPlant::Impl {
  std::vector<std::pair<std::string, double>> values;  // the parameters that differ from the model's
  model::Evaluator f;
  PlantSpec spec;
  double Ts = 0.0;
  double eps = 0.0;  // times this close to a sample instant count as that instant
  Forcing forcing;
  std::unique_ptr<CvodePlant> plain;           // no lag, no disturbance: the nominal integration
  std::unique_ptr<detail::CvodeSession> forced;  // otherwise
  int nx = 0, nu = 0;
  BoundedVec<kMaxStates + kMaxInputs> z;       // x, then the lag state
  std::vector<double> breaks;                  // step and sine start times, sorted
  std::vector<InputVec> delay_line;                // the last delay_steps commands, oldest at head
  std::size_t head = 0;
  std::vector<NormalSource> gust_rng;
  std::vector<InputVec> gust;                    // g(k) of each gust disturbance
  std::vector<double> gust_a;                  // exp(-Ts/tau)
  std::vector<InputVec> gust_sigma;
  NormalSource sensor_rng{0};
  bool noisy = false, biased = false;
  long steps = 0;

  Impl(const model::Model& nominal, const PlantSpec& s, const IntegratorSettings& ig, double ts, const InputVec& u0)
      : values((validate(s, nominal), s.simulated(nominal))), f(nominal, values), spec(s), Ts(ts), eps(1e-9 * ts),
        sensor_rng(s.sensors.seed) {
    nx = nominal.nx();
    nu = nominal.nu();
    z.setZero(nx + nu);
    forcing.u.setZero(nu);
    forcing.held.setZero(nu);
    if (!(Ts > 0) || !std::isfinite(Ts)) throw std::invalid_argument("plant: Ts must be finite and > 0");
    forcing.f = &f;
    forcing.lag_s = spec.actuator.lag_s;
    for (const auto& d : spec.disturbances) {
      if (d.kind == DisturbanceKind::Sine) forcing.sines.push_back(d);
      if (d.kind != DisturbanceKind::Gust) breaks.push_back(d.t);
      if (d.kind == DisturbanceKind::Gust) {
        gust_rng.emplace_back(d.seed);
        gust_a.push_back(std::exp(-Ts / d.tau_s));
        gust_sigma.push_back(d.sigma);
        InputVec g(nu);
        for (int i = 0; i < nu; ++i) g[i] = d.sigma[i] * gust_rng.back().next();
        gust.push_back(g);
      }
    }
    std::sort(breaks.begin(), breaks.end());
    forcing.on.assign(forcing.sines.size(), 0);
    if (spec.actuator.lag_s == 0.0 && !spec.disturbed())
      plain = std::make_unique<CvodePlant>(nominal, ig, values);
    else
      forced = std::make_unique<detail::CvodeSession>(spec.actuator.lag_s > 0 ? nx + nu : nx, forced_rhs,
                                                      &forcing, ig);
    delay_line.assign(static_cast<std::size_t>(spec.actuator.delay_steps), u0);
    noisy = (spec.sensors.noise_sigma.array() != 0).any();
    biased = (spec.sensors.bias.array() != 0).any();
  }

  // Steps on at scenario time t, plus the gusts held over the sample.
  InputVec held_at(double t) const {
    InputVec d = InputVec::Zero(nu);
    for (const auto& v : gust) d += v;
    for (const auto& s : spec.disturbances)
      if (s.kind == DisturbanceKind::Step && s.t <= t + eps) d += s.torque;
    return d;
  }
  // d(t) at a sample instant: what acts over the sample that starts there.
  InputVec disturbance_at(double t) {
    forcing.switch_at(t, eps);
    InputVec s;
    forcing.sine_torque(t, s);
    return held_at(t) + s;
  }
  InputVec delayed(const InputVec& u) {
    if (delay_line.empty()) return u;
    const InputVec out = delay_line[head];
    delay_line[head] = u;
    head = (head + 1) % delay_line.size();
    return out;
  }
  StateVec measure(const StateVec& x) {
    StateVec m = x;
    if (noisy)
      for (int i = 0; i < nx; ++i) m[i] += spec.sensors.noise_sigma[i] * sensor_rng.next();
    if (biased) m += spec.sensors.bias;
    return m;
  }
  // Integrates [t_k, t_k + Ts) in pieces split at the step and sine start times inside it.
  void integrate_forced(double tk, const InputVec& u) {
    forcing.u = u;
    double a = 0.0;  // local time of the piece's start
    auto piece = [&](double b) {
      forcing.t0 = tk + a;
      forcing.held = held_at(tk + a);
      forcing.switch_at(tk + a, eps);
      steps += forced->integrate(z.data(), b - a);
      a = b;
    };
    for (const double tb : breaks) {
      const double s = tb - tk;
      if (s > a + eps && s < Ts - eps) piece(s);
    }
    piece(Ts);
  }
};

SimulatedPlant::SimulatedPlant(const model::Model& nominal, const PlantSpec& spec, const IntegratorSettings& ig,
                               double Ts, const StateVec& x0, const InputVec& u_prev0)
    : impl_(std::make_unique<Impl>(nominal, spec, ig, Ts, u_prev0)) {
  auto& I = *impl_;
  if (x0.size() != I.nx || u_prev0.size() != I.nu)
    throw std::invalid_argument("plant: x0 has " + std::to_string(x0.size()) + " and u_prev0 " +
                                std::to_string(u_prev0.size()) + " entries; model '" + nominal.name() + "' has " +
                                std::to_string(I.nx) + " states and " + std::to_string(I.nu) + " inputs");
  if (!x0.allFinite() || !u_prev0.allFinite()) throw std::invalid_argument("plant: non-finite x0 or u_prev0");
  I.z.head(I.nx) = x0;
  I.z.tail(I.nu) = u_prev0;  // tau_a(0) = u(-1)
  s_.x_true = x0;
  s_.x_meas = I.measure(x0);
  s_.disturbance = I.disturbance_at(0.0);
  s_.torque = u_prev0;
  x_meas_prev_ = s_.x_meas;
}

SimulatedPlant::~SimulatedPlant() = default;

void SimulatedPlant::advance(const InputVec& u_cmd) {
  auto& I = *impl_;
  if (u_cmd.size() != I.nu)
    throw std::invalid_argument("plant: a command of " + std::to_string(u_cmd.size()) + " entries for " +
                                std::to_string(I.nu) + " inputs");
  if (!u_cmd.allFinite()) throw std::invalid_argument("plant: non-finite command");
  const double tk = s_.step * I.Ts;
  const InputVec u = I.delayed(u_cmd);
  if (I.plain) {
    I.z.head(I.nx) = I.plain->advance(I.z.head(I.nx), u, I.Ts);
  } else {
    I.integrate_forced(tk, u);
  }
  const int k = s_.step + 1;
  const double t = k * I.Ts;
  if (!I.z.allFinite())
    throw std::runtime_error("plant: the state is no longer finite at t = " + std::to_string(t) + " s");
  for (std::size_t g = 0; g < I.gust.size(); ++g) {
    const double a = I.gust_a[g], b = std::sqrt(1.0 - a * a);
    for (int i = 0; i < I.nu; ++i) I.gust[g][i] = a * I.gust[g][i] + I.gust_sigma[g][i] * b * I.gust_rng[g].next();
  }
  x_meas_prev_ = s_.x_meas;
  s_.step = k;
  s_.t = t;
  s_.x_true = I.z.head(I.nx);
  s_.x_meas = I.measure(s_.x_true);
  s_.disturbance = I.disturbance_at(t);
  s_.torque = I.forcing.lag_s > 0 ? InputVec(I.z.tail(I.nu)) : u;
}

const std::vector<model::Parameter>& SimulatedPlant::parameters() const { return impl_->f.parameters(); }

long SimulatedPlant::integrator_steps() const {
  return impl_->plain ? impl_->plain->total_steps() : impl_->steps;
}

}  // namespace tsmpc::control
