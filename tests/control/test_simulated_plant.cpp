// The simulated plant beyond the model: each perturbation checked against an independent
// computation (a fixed-step RK4 written here with the forcing as a function of time, closed forms,
// the OU recursion rebuilt from the generator, moments of the noise).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <numbers>
#include <random>

#include "control/config.hpp"
#include "control/noise.hpp"
#include "control/simulated_plant.hpp"
#include "default_config.hpp"
#include "eigen_checks.hpp"

using namespace tsmpc::control;
namespace qtw = tsmpc::qtw;
using qtw::Vec3;
using qtw::Vec6;
using tsmpc::test::Same;

namespace {

constexpr double kTs = 0.1;
const qtw::VehicleParams kVehicle{};

// RK4 of eq. (23) with torque u + d(t) over [t0, t0 + h * n], independent of the plant's pieces.
template <typename D>
Vec6 rk4(const qtw::VehicleParams& p, Vec6 x, const Vec3& u, D d, double t0, double dt, int n) {
  const double h = dt / n;
  double t = t0;
  for (int i = 0; i < n; ++i) {
    const Vec6 k1 = qtw::attitude_rhs(p, x, u + d(t));
    const Vec6 k2 = qtw::attitude_rhs(p, x + 0.5 * h * k1, u + d(t + 0.5 * h));
    const Vec6 k3 = qtw::attitude_rhs(p, x + 0.5 * h * k2, u + d(t + 0.5 * h));
    const Vec6 k4 = qtw::attitude_rhs(p, x + h * k3, u + d(t + h));
    x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    t += h;
  }
  return x;
}

Vec6 moving_state() {
  Vec6 x;
  x << 0.1, 0.3, -0.2, 0.25, 0.4, -0.35;
  return x;
}

}  // namespace

TEST(SimulatedPlant, NominalSpecIsTheModelPlantBitForBit) {
  PlantSpec spec;
  ASSERT_TRUE(spec.nominal());
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), Vec3::Zero());
  CvodePlant ref(tsmpc::test::qtw_model());
  Vec6 x = moving_state();
  for (int k = 0; k < 20; ++k) {
    const Vec3 u(0.01 * std::sin(k), -0.02 * std::cos(k), 0.005 * k / 20.0);
    ASSERT_TRUE(Same(sim.sample().x_true, x));
    ASSERT_TRUE(Same(sim.sample().x_meas, x));
    ASSERT_TRUE(Same(sim.sample().disturbance, Vec3::Zero()));
    sim.advance(u);
    x = ref.advance(x, u, kTs);
  }
  EXPECT_TRUE(Same(sim.sample().x_true, x));
}

TEST(SimulatedPlant, ScaleMultipliesTheSimulatedVehicleOnly) {
  PlantSpec spec;
  spec.scale["Ixx"] = 1.3;
  spec.scale["Iyy"] = 0.7;
  EXPECT_FALSE(spec.nominal());
  const auto values = spec.simulated(tsmpc::test::qtw_model());
  ASSERT_EQ(values.size(), 2u) << "only the parameters that differ";
  EXPECT_EQ(values[0].first, "Ixx");
  EXPECT_DOUBLE_EQ(values[0].second, 1.3 * kVehicle.Ixx);
  EXPECT_EQ(values[1].first, "Iyy");
  EXPECT_DOUBLE_EQ(values[1].second, 0.7 * kVehicle.Iyy);
  qtw::VehicleParams v = kVehicle;  // the hand-written model's, for the oracle
  v.Ixx = values[0].second;
  v.Iyy = values[1].second;
  // a1..a3 follow from the scaled inertias.
  EXPECT_DOUBLE_EQ(v.a1(), (v.Iyy - v.Izz) / v.Ixx);
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), Vec3::Zero());
  const Vec3 u(0.05, -0.03, 0.01);
  sim.advance(u);
  const Vec6 want = rk4(v, moving_state(), u, [](double) { return Vec3::Zero().eval(); }, 0, kTs, 2000);
  EXPECT_LT((sim.sample().x_true - want).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(SimulatedPlant, StepInsideASampleActsFromItsOwnTime) {
  PlantSpec spec;
  Disturbance d;
  d.kind = DisturbanceKind::Step;
  d.t = 0.35;  // inside sample 3 = [0.3, 0.4)
  const Vec3 torque(0.008, -0.006, 0.003);
  d.torque = torque;
  spec.disturbances.push_back(d);
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), Vec3::Zero());
  const Vec3 u(0.01, 0.02, -0.01);
  Vec6 x = moving_state();
  for (int k = 0; k < 6; ++k) {
    const double t0 = k * kTs;
    // The oracle splits the sample at the step's time itself.
    if (t0 < d.t && d.t < t0 + kTs) {
      x = rk4(kVehicle, x, u, [](double) { return Vec3::Zero().eval(); }, t0, d.t - t0, 1000);
      x = rk4(kVehicle, x, u, [&](double) { return torque; }, d.t, t0 + kTs - d.t, 1000);
    } else {
      x = rk4(kVehicle, x, u, [&](double t) { return t >= d.t ? torque : Vec3::Zero().eval(); }, t0, kTs, 2000);
    }
    sim.advance(u);
    ASSERT_LT((sim.sample().x_true - x).cwiseAbs().maxCoeff(), 1e-8) << "sample " << k;  // CVODE at rtol 1e-10
    EXPECT_TRUE(Same(sim.sample().disturbance, (k + 1) * kTs >= d.t ? torque : Vec3::Zero().eval())) << "d at t_" << k + 1;
  }
  // Acting from the start of its sample instead would be visibly different.
  SimulatedPlant again(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), Vec3::Zero());
  Vec6 y = moving_state();
  for (int k = 0; k < 4; ++k) {
    y = rk4(kVehicle, y, u, [&](double t) { return t >= 0.3 - 1e-12 ? torque : Vec3::Zero().eval(); }, k * kTs,
            kTs, 1000);
    again.advance(u);
  }
  EXPECT_GT((again.sample().x_true - y).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(SimulatedPlant, SineIsIntegratedAsAFunctionOfTime) {
  PlantSpec spec;
  Disturbance d;
  d.kind = DisturbanceKind::Sine;
  d.t = 0.12;
  const Vec3 amplitude(0.02, 0.01, 0.005);
  d.amplitude = amplitude;
  d.frequency_hz = 2.3;  // several periods per second: a held value per sample would be far off
  d.phase = 0.3;
  spec.disturbances.push_back(d);
  auto sine = [&](double t) {
    return (amplitude * std::sin(2 * std::numbers::pi * d.frequency_hz * (t - d.t) + d.phase)).eval();
  };
  auto none = [](double) { return Vec3::Zero().eval(); };
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), Vec3::Zero());
  const Vec3 u(-0.01, 0.0, 0.02);
  Vec6 x = moving_state();
  for (int k = 0; k < 10; ++k) {
    const double t0 = k * kTs;
    if (t0 < d.t && d.t < t0 + kTs) {
      x = rk4(kVehicle, x, u, none, t0, d.t - t0, 1000);
      x = rk4(kVehicle, x, u, sine, d.t, t0 + kTs - d.t, 1000);
    } else {
      x = t0 + kTs <= d.t ? rk4(kVehicle, x, u, none, t0, kTs, 2000) : rk4(kVehicle, x, u, sine, t0, kTs, 2000);
    }
    sim.advance(u);
    ASSERT_LT((sim.sample().x_true - x).cwiseAbs().maxCoeff(), 1e-8) << "sample " << k;  // CVODE at rtol 1e-10
    const double t1 = (k + 1) * kTs;
    ASSERT_EQ(sim.sample().disturbance.size(), 3);
    ASSERT_LT((sim.sample().disturbance - (t1 >= d.t ? sine(t1) : none(t1))).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(SimulatedPlant, LagFollowsTheFirstOrderClosedForm) {
  // From rest with only roll torque, theta_dot = psi_dot = 0 stay 0, so phi_ddot = tau_a / Ixx with
  // tau_a(t) = u + (tau0 - u) e^{-t/T}: phi_dot(t) = (u t + (tau0 - u) T (1 - e^{-t/T})) / Ixx.
  PlantSpec spec;
  spec.actuator.lag_s = 0.05;
  const double T = spec.actuator.lag_s, tau0 = 0.01, u = 0.04;
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, Vec6::Zero(), Vec3(tau0, 0, 0));
  EXPECT_DOUBLE_EQ(sim.sample().torque[0], tau0);
  for (int k = 1; k <= 5; ++k) {
    sim.advance(Vec3(u, 0, 0));
    const double t = k * kTs, e = std::exp(-t / T);
    EXPECT_NEAR(sim.sample().torque[0], u + (tau0 - u) * e, 1e-9);
    const double phi_dot = (u * t + (tau0 - u) * T * (1 - e)) / kVehicle.Ixx;
    const double phi = (u * t * t / 2 + (tau0 - u) * T * (t - T * (1 - e))) / kVehicle.Ixx;
    EXPECT_NEAR(sim.sample().x_true[1], phi_dot, 1e-8);
    EXPECT_NEAR(sim.sample().x_true[0], phi, 1e-8);
    EXPECT_EQ(sim.sample().x_true[3], 0.0);
  }
}

TEST(SimulatedPlant, DelayAppliesTheCommandOfDelayStepsEarlier) {
  PlantSpec spec;
  spec.actuator.delay_steps = 2;
  const Vec3 u0(0.01, -0.01, 0.0);
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), u0);
  CvodePlant ref(tsmpc::test::qtw_model());
  Vec6 x = moving_state();
  std::vector<Vec3> cmds;
  for (int k = 0; k < 8; ++k) {
    cmds.push_back(Vec3(0.01 * k, -0.005 * k, 0.002 * k));
    const Vec3 applied = k >= 2 ? cmds[k - 2] : u0;
    sim.advance(cmds.back());
    x = ref.advance(x, applied, kTs);
    ASSERT_TRUE(Same(sim.sample().x_true, x)) << "sample " << k;  // the nominal integration, bit for bit
    ASSERT_TRUE(Same(sim.sample().torque, applied));
  }
}

TEST(SimulatedPlant, GustIsTheOrnsteinUhlenbeckRecursionOfItsOwnGenerator) {
  PlantSpec spec;
  Disturbance g;
  g.kind = DisturbanceKind::Gust;
  g.sigma = Vec3(0.002, 0.001, 0.0);
  g.tau_s = 0.5;
  g.seed = 7;
  spec.disturbances.push_back(g);
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, Vec6::Zero(), Vec3::Zero());
  NormalSource w(g.seed);
  const double a = std::exp(-kTs / g.tau_s), b = std::sqrt(1 - a * a);
  Vec3 want;
  for (int i = 0; i < 3; ++i) want[i] = g.sigma[i] * w.next();
  for (int k = 0; k < 50; ++k) {
    ASSERT_TRUE(Same(sim.sample().disturbance, want)) << "g(" << k << ")";
    sim.advance(Vec3::Zero());
    for (int i = 0; i < 3; ++i) want[i] = a * want[i] + g.sigma[i] * b * w.next();
  }
}

TEST(SimulatedPlant, GustHasItsStationaryVarianceAndCorrelation) {
  // The recursion's statistics (no plant needed): var = sigma^2, lag-1 correlation = a.
  const double sigma = 0.002, a = std::exp(-kTs / 0.5), b = std::sqrt(1 - a * a);
  NormalSource w(11);
  double g = sigma * w.next(), s2 = 0, s11 = 0;
  const int n = 400000;
  for (int k = 0; k < n; ++k) {
    const double next = a * g + sigma * b * w.next();
    s2 += g * g;
    s11 += g * next;
    g = next;
  }
  // Effective sample size ~ n (1 - a) / (1 + a): relative standard errors below 1 %.
  EXPECT_NEAR(std::sqrt(s2 / n) / sigma, 1.0, 0.02);
  EXPECT_NEAR(s11 / s2, a, 0.01);
}

TEST(SimulatedPlant, SensorsAddBiasAndSeededNoiseToTheTrueState) {
  PlantSpec spec;
  spec.sensors.noise_sigma = Vec6(0.001, 0.002, 0.001, 0.002, 0.001, 0.002);
  spec.sensors.bias = Vec6(0.01, 0, -0.02, 0, 0, 0.005);
  spec.sensors.seed = 3;
  SimulatedPlant sim(tsmpc::test::qtw_model(), spec, {}, kTs, moving_state(), Vec3::Zero());
  CvodePlant ref(tsmpc::test::qtw_model());
  NormalSource w(3);
  Vec6 x = moving_state(), prev_meas;
  for (int k = 0; k < 10; ++k) {
    ASSERT_TRUE(Same(sim.sample().x_true, x));  // noise never enters the dynamics
    Vec6 meas = x;
    for (int i = 0; i < 6; ++i) meas[i] += spec.sensors.noise_sigma[i] * w.next();
    meas += spec.sensors.bias;
    ASSERT_TRUE(Same(sim.sample().x_meas, meas));
    ASSERT_TRUE(Same(sim.previous_measurement(), k == 0 ? meas : prev_meas));
    prev_meas = meas;
    sim.advance(Vec3(0.01, 0, 0));
    x = ref.advance(x, Vec3(0.01, 0, 0), kTs);
  }
}

TEST(NormalSource, UniformIsTheStandardGeneratorsTop53Bits) {
  NormalSource s(42);
  std::mt19937_64 g(42);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(s.uniform(), (static_cast<double>(g() >> 11) + 0.5) / 9007199254740992.0);
  // The standard fixes mt19937_64's 10000th output for the default seed.
  std::mt19937_64 d;
  d.discard(9999);
  EXPECT_EQ(d(), 9981545732273789042ull);
}

TEST(NormalSource, DrawsHaveStandardNormalMoments) {
  NormalSource s(1);
  const int n = 1000000;
  double m1 = 0, m2 = 0, m4 = 0;
  for (int i = 0; i < n; ++i) {
    const double v = s.next();
    m1 += v;
    m2 += v * v;
    m4 += v * v * v * v;
  }
  m1 /= n, m2 /= n, m4 /= n;
  EXPECT_NEAR(m1, 0.0, 5 * std::sqrt(1.0 / n));
  EXPECT_NEAR(m2, 1.0, 5 * std::sqrt(2.0 / n));
  EXPECT_NEAR(m4, 3.0, 5 * std::sqrt(96.0 / n));  // var(v^4) = 105 - 9
  NormalSource a(9), b(9), c(10);
  EXPECT_EQ(a.next(), b.next());
  EXPECT_NE(a.next(), c.next());
}

TEST(SimulatedPlant, RefusesANonFiniteCommand) {
  SimulatedPlant sim(tsmpc::test::qtw_model(), {}, {}, kTs, Vec6::Zero(), Vec3::Zero());
  EXPECT_THROW(sim.advance(Vec3(std::nan(""), 0, 0)), std::invalid_argument);
}

TEST(SimulatedPlant, RefusesVectorsNotSizedForTheModel) {
  const auto& m = tsmpc::test::qtw_model();
  EXPECT_THROW(SimulatedPlant(m, {}, {}, kTs, StateVec::Zero(5), Vec3::Zero()), std::invalid_argument);
  EXPECT_THROW(SimulatedPlant(m, {}, {}, kTs, Vec6::Zero(), InputVec::Zero(4)), std::invalid_argument);
  SimulatedPlant sim(m, {}, {}, kTs, Vec6::Zero(), Vec3::Zero());
  EXPECT_THROW(sim.advance(InputVec::Zero(2)), std::invalid_argument);
  EXPECT_EQ(sim.sample().step, 0) << "a refused command does not advance";
  // The spec's vectors: disturbances one entry per input, sensors one per state (or none).
  const auto message = [&](const PlantSpec& spec) -> std::string {
    try {
      validate(spec, m);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  };
  PlantSpec spec;
  EXPECT_EQ(message(spec), "(accepted)") << "empty sensor vectors: no noise, no bias";
  Disturbance d;
  d.kind = DisturbanceKind::Step;
  d.torque = InputVec::Zero(2);
  spec.disturbances.push_back(d);
  EXPECT_NE(message(spec).find("disturbances[0].torque: must have 3 entries (one per input), got 2"), std::string::npos)
      << message(spec);
  EXPECT_THROW(SimulatedPlant(m, spec, {}, kTs, Vec6::Zero(), Vec3::Zero()), std::invalid_argument);
  spec.disturbances.clear();
  spec.sensors.noise_sigma = StateVec::Zero(7);
  EXPECT_NE(message(spec).find("sensors.noise_sigma: must have 6 entries (one per state), got 7"), std::string::npos)
      << message(spec);
}

namespace {
std::string with_plant_keys(const std::string& extra) {
  std::ifstream f(TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str() + extra;
}
std::string config_error(const std::string& extra) {
  try {
    parse_system_config(with_plant_keys(extra), "test.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}
}  // namespace

TEST(PlantConfig, AbsentKeysAreTheNominalPlant) {
  const SystemConfig c = parse_system_config(with_plant_keys(""), "test.yaml");
  EXPECT_TRUE(c.plant.nominal());
}

TEST(PlantConfig, ReadsEveryKey) {
  const SystemConfig c = load_system_config(TSMPC_SOURCE_DIR "/deploy/config/paper-step-perturbed.yaml");
  const PlantSpec& p = c.plant;
  EXPECT_FALSE(p.nominal());
  EXPECT_DOUBLE_EQ(p.scale.at("Ixx"), 1.3);
  EXPECT_DOUBLE_EQ(p.scale.at("Iyy"), 0.7);
  EXPECT_EQ(p.actuator.delay_steps, 0);
  EXPECT_DOUBLE_EQ(p.actuator.lag_s, 0.02);
  ASSERT_EQ(p.disturbances.size(), 3u);
  EXPECT_EQ(p.disturbances[0].kind, DisturbanceKind::Step);
  EXPECT_DOUBLE_EQ(p.disturbances[0].t, 3.05);
  EXPECT_DOUBLE_EQ(p.disturbances[0].torque[1], -0.006);
  EXPECT_EQ(p.disturbances[1].kind, DisturbanceKind::Sine);
  EXPECT_DOUBLE_EQ(p.disturbances[1].frequency_hz, 0.4);
  EXPECT_DOUBLE_EQ(p.disturbances[1].phase, 0.3);
  EXPECT_EQ(p.disturbances[2].kind, DisturbanceKind::Gust);
  EXPECT_EQ(p.disturbances[2].seed, 7u);
  EXPECT_DOUBLE_EQ(p.disturbances[2].tau_s, 0.5);
  EXPECT_DOUBLE_EQ(p.sensors.noise_sigma[3], 0.002);
  EXPECT_EQ(p.sensors.seed, 3u);
  // The controllers' vehicle stays nominal.
  EXPECT_DOUBLE_EQ(c.model->parameter("Ixx"), 0.03504);
  EXPECT_DOUBLE_EQ(p.simulated(*c.model).at(0).second, 1.3 * 0.03504);
}

TEST(PlantConfig, BadValuesNameTheKey) {
  EXPECT_NE(config_error("plant: {scale: {Ixx: 0}}\n").find("plant.scale.Ixx"), std::string::npos);
  EXPECT_NE(config_error("plant: {scale: {Ixy: 1}}\n").find("plant.scale.Ixy: unknown key"), std::string::npos);
  EXPECT_NE(config_error("plant: {actuator: {delay_steps: -1}}\n").find("plant.actuator.delay_steps"),
            std::string::npos);
  EXPECT_NE(config_error("plant: {actuator: {lag_s: -0.1}}\n").find("plant.actuator.lag_s"), std::string::npos);
  EXPECT_NE(config_error("plant: {vehicle: {Izy: 1}}\n").find("plant.vehicle.Izy: unknown key"), std::string::npos);
  EXPECT_NE(config_error("plant: {parameters: {Izz: .nan}}\n").find("plant.parameters.Izz: is NaN"), std::string::npos);
  EXPECT_NE(config_error("disturbances:\n  - {kind: step, t: 1, torque: [0, 0, 0]}\n  - {kind: gust, sigma: [0, -1, 0], "
                         "tau_s: 1}\n")
                .find("disturbances[1].sigma: must be >= 0"),
            std::string::npos);
  EXPECT_NE(config_error("disturbances:\n  - {kind: gust, sigma: [0, 1, 0], tau_s: 0}\n").find("disturbances[0].tau_s"),
            std::string::npos);
  EXPECT_NE(config_error("disturbances:\n  - {kind: wind, t: 1}\n").find("disturbances[0].kind: unknown disturbance kind 'wind'"),
            std::string::npos);
  EXPECT_NE(config_error("disturbances:\n  - {kind: sine, amplitude: [1, 1, 1], frequency_hz: 0}\n")
                .find("disturbances[0].frequency_hz"),
            std::string::npos);
  EXPECT_NE(config_error("disturbances:\n  - {kind: step, t: 1, torque: [0, 0]}\n").find("disturbances[0].torque"),
            std::string::npos);
  EXPECT_NE(config_error("sensors: {noise_sigma: [0, 0, 0, -0.1, 0, 0]}\n").find("sensors.noise_sigma"),
            std::string::npos);
  EXPECT_NE(config_error("sensors: {seed: -3}\n").find("sensors.seed"), std::string::npos);
  EXPECT_NE(config_error("sensors: {bias: [0, 0, 0, .nan, 0, 0]}\n").find("sensors.bias"), std::string::npos);
}
