#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "metrics/indexes.hpp"

using namespace tsmpc::metrics;

namespace {

std::vector<double> sample(const std::function<double(double)>& f, double Ts, double T) {
  std::vector<double> y;
  for (std::size_t k = 0; static_cast<double>(k) * Ts <= T; ++k) y.push_back(f(static_cast<double>(k) * Ts));
  return y;
}

// Root of f in [a, b] by bisection, f(a) and f(b) of opposite signs: independent of the code
// under test, which interpolates samples.
double bisect(const std::function<double(double)>& f, double a, double b) {
  double fa = f(a);
  for (int i = 0; i < 200 && b - a > 1e-14; ++i) {
    const double m = 0.5 * (a + b);
    const double fm = f(m);
    if ((fm > 0) == (fa > 0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

template <typename F>
void expect_invalid(F f, const std::string& arg) {
  try {
    f();
    ADD_FAILURE() << "expected std::invalid_argument naming " << arg;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'" + arg + "'"), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(StepIndexes, FirstOrderClosedForm) {
  const double tau = 0.5, y0 = 1.0, r = 3.0, Ts = 1e-3 * tau;
  const auto y = sample([&](double t) { return y0 + (r - y0) * (1 - std::exp(-t / tau)); }, Ts,
                        12 * tau);
  const auto s = step_indexes(y, Ts, y0, r);
  ASSERT_TRUE(s.rose);
  ASSERT_TRUE(s.settled);
  // Linear interpolation of an exponential: error ~ Ts^2/(8 tau), far below Ts.
  EXPECT_NEAR(s.rise_time, tau * std::log(9.0), 1e-6 * tau);
  EXPECT_NEAR(s.settling_time, tau * std::log(50.0), 1e-6 * tau);
  EXPECT_EQ(s.overshoot_pct, 0.0);
  EXPECT_NEAR(s.static_error, (r - y0) * std::exp(-12.0), 1e-9);
}

TEST(StepIndexes, StepDownIsMirrored) {
  const double tau = 1.0, y0 = 2.0, r = -1.0, Ts = 1e-3;
  const auto y = sample([&](double t) { return y0 + (r - y0) * (1 - std::exp(-t / tau)); }, Ts, 15);
  const auto s = step_indexes(y, Ts, y0, r);
  EXPECT_NEAR(s.rise_time, std::log(9.0), 1e-6);
  EXPECT_NEAR(s.settling_time, std::log(50.0), 1e-6);
  EXPECT_EQ(s.overshoot_pct, 0.0);
}

TEST(StepIndexes, SecondOrderUnderdamped) {
  const double zeta = 0.3, wn = 2.0;
  const double wd = wn * std::sqrt(1 - zeta * zeta);
  const auto f = [&](double t) {
    return 1 - std::exp(-zeta * wn * t) *
                   (std::cos(wd * t) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * t));
  };
  const double Ts = 1e-3 / (zeta * wn), T = 20.0;
  const auto y = sample(f, Ts, T);
  const auto s = step_indexes(y, Ts, 0.0, 1.0);
  ASSERT_TRUE(s.rose);
  ASSERT_TRUE(s.settled);

  EXPECT_NEAR(s.overshoot_pct, 100 * std::exp(-zeta * std::numbers::pi / std::sqrt(1 - zeta * zeta)),
              1e-4);

  // Rise: y is monotonic up to its first peak at pi/wd.
  const double tp = std::numbers::pi / wd;
  const double t10 = bisect([&](double t) { return f(t) - 0.1; }, 0, tp);
  const double t90 = bisect([&](double t) { return f(t) - 0.9; }, 0, tp);
  EXPECT_NEAR(s.rise_time, t90 - t10, 1e-3 * Ts);

  // Settling: dense scan of the closed form for the last time |y - 1| > 2 %, then bisection.
  const double dt = 1e-5;
  double last = 0;
  for (double t = 0; t <= T; t += dt)
    if (std::abs(f(t) - 1) > 0.02) last = t;
  const double ts = bisect([&](double t) { return std::abs(f(t) - 1) - 0.02; }, last, last + dt);
  // The sampled record sees the same last excursion; the interpolated exit is within a
  // small fraction of Ts of the true one.
  EXPECT_NEAR(s.settling_time, ts, 1e-2 * Ts);
  EXPECT_LE(s.static_error, std::exp(-zeta * wn * T) / std::sqrt(1 - zeta * zeta));
}

TEST(StepIndexes, NeverRisesNorSettlesGivesNaNNotANumber) {
  const std::vector<double> y(100, 0.5);  // stalls at half the step
  const auto s = step_indexes(y, 0.01, 0.0, 1.0);
  EXPECT_FALSE(s.rose);
  EXPECT_TRUE(std::isnan(s.rise_time));
  EXPECT_FALSE(s.settled);
  EXPECT_TRUE(std::isnan(s.settling_time));
  EXPECT_EQ(s.overshoot_pct, 0.0);
  EXPECT_DOUBLE_EQ(s.static_error, 0.5);
}

TEST(StepIndexes, SustainedOscillationDoesNotSettle) {
  const double Ts = 1e-2;
  const auto y = sample([](double t) { return 1 - std::cos(3 * t); }, Ts, 10);
  const auto s = step_indexes(y, Ts, 0.0, 1.0);
  EXPECT_TRUE(s.rose);
  EXPECT_FALSE(s.settled);
  EXPECT_TRUE(std::isnan(s.settling_time));
  EXPECT_NEAR(s.overshoot_pct, 100.0, 0.1);
}

TEST(StepIndexes, InterpolatesBetweenCoarseSamples) {
  // A ramp reaching 1 at t = 1.2 (a sample instant), then flat: linear between every pair of
  // samples, so interpolation is exact even at Ts = 0.3.
  const double Ts = 0.3;
  const auto y = sample([](double t) { return std::min(t / 1.2, 1.0); }, Ts, 3);
  const auto s = step_indexes(y, Ts, 0.0, 1.0);
  EXPECT_NEAR(s.rise_time, 0.8 * 1.2, 1e-12);
  EXPECT_NEAR(s.settling_time, 0.98 * 1.2, 1e-12);
}

TEST(StepIndexes, RejectsBadInput) {
  const std::vector<double> y{0, 0.5, 1};
  expect_invalid([&] { step_indexes({}, 0.1, 0, 1); }, "y");
  expect_invalid([&] { step_indexes(std::vector<double>{0, NAN, 1}, 0.1, 0, 1); }, "y");
  expect_invalid([&] { step_indexes(y, 0.0, 0, 1); }, "Ts");
  expect_invalid([&] { step_indexes(y, -1.0, 0, 1); }, "Ts");
  expect_invalid([&] { step_indexes(y, NAN, 0, 1); }, "Ts");
  expect_invalid([&] { step_indexes(y, 0.1, 1, 1); }, "r");
  expect_invalid([&] { step_indexes(y, 0.1, NAN, 1); }, "y0");
  expect_invalid([&] { step_indexes(y, 0.1, 0, INFINITY); }, "r");
  expect_invalid([&] { step_indexes(y, 0.1, 0, 1, 0.0); }, "band");
}

TEST(ControlIndexes, ConstantInput) {
  const double u = 1.7, Ts = 0.01;
  const std::vector<double> v(250, u);
  const auto c = control_indexes(v, Ts);
  EXPECT_NEAR(c.varu, 0.0, 1e-15);
  EXPECT_NEAR(c.cse, Ts * 250 * u * u, 1e-12);
  EXPECT_NEAR(c.cee, Ts * u * u, 1e-15);  // the one move from u(-1) = 0
  EXPECT_NEAR(control_indexes(v, Ts, u).cee, 0.0, 1e-15);
}

TEST(ControlIndexes, Ramp) {
  const double a = 0.05, Ts = 0.02;
  const std::size_t n = 400;
  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = a * static_cast<double>(k);
  const auto c = control_indexes(v, Ts);
  EXPECT_NEAR(c.cee, Ts * static_cast<double>(n - 1) * a * a, 1e-12);  // du(0) = 0 - 0
  EXPECT_NEAR(control_indexes(v, Ts, -a).cee, Ts * static_cast<double>(n) * a * a, 1e-12);
  const double N = static_cast<double>(n);
  EXPECT_NEAR(c.varu, a * a * (N * N - 1) / 12.0, 1e-9);
  EXPECT_NEAR(c.cse, Ts * a * a * (N - 1) * N * (2 * N - 1) / 6.0, 1e-9);
}

TEST(ControlIndexes, RejectsBadInput) {
  expect_invalid([] { control_indexes({}, 0.1); }, "u");
  expect_invalid([] { control_indexes(std::vector<double>{1, INFINITY}, 0.1); }, "u");
  expect_invalid([] { control_indexes(std::vector<double>{1}, 0.0); }, "Ts");
  expect_invalid([] { control_indexes(std::vector<double>{1}, 0.1, NAN); }, "u_prev0");
}

TEST(StabilityDegreeIndex, SlowestLoopDecides) {
  EXPECT_NEAR(stability_degree_index(std::vector<double>{0.9, 0.5}), 10.0, 1e-12);
  EXPECT_NEAR(stability_degree_index(std::vector<double>{1.05, 0.2}), -5.0, 1e-12);
  expect_invalid([] { stability_degree_index({}); }, "spectral_radii");
  expect_invalid([] { stability_degree_index(std::vector<double>{-0.1}); }, "spectral_radii");
  expect_invalid([] { stability_degree_index(std::vector<double>{NAN}); }, "spectral_radii");
}

TEST(Summarize, OneToHundred) {
  std::vector<double> v;
  for (int i = 100; i >= 1; --i) v.push_back(i);  // unsorted input
  const auto s = summarize(v);
  EXPECT_EQ(s.n, 100u);
  EXPECT_DOUBLE_EQ(s.median, 50.5);
  EXPECT_DOUBLE_EQ(s.p99, 99.0);
  EXPECT_DOUBLE_EQ(s.max, 100.0);
  EXPECT_DOUBLE_EQ(s.mean, 50.5);
}

TEST(Summarize, SmallAndOddSamples) {
  const auto s = summarize(std::vector<double>{5, 1, 3, 2, 4});
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_DOUBLE_EQ(s.p99, 5.0);  // ceil(4.95) = rank 5
  const auto one = summarize(std::vector<double>{7});
  EXPECT_DOUBLE_EQ(one.median, 7.0);
  EXPECT_DOUBLE_EQ(one.p99, 7.0);
  EXPECT_DOUBLE_EQ(one.mean, 7.0);
  std::vector<double> k1000(1000);
  for (int i = 0; i < 1000; ++i) k1000[i] = i + 1;
  EXPECT_DOUBLE_EQ(summarize(k1000).p99, 990.0);
  expect_invalid([] { summarize({}); }, "samples");
  expect_invalid([] { summarize(std::vector<double>{1, NAN}); }, "samples");
}

TEST(Saturation, CountsSamplesAndTheLongestRunOnEitherBound) {
  const double lo = -0.1, hi = 0.1, tol = 1e-9;
  // on:      0    1   1    0   1   1   1    0     1      1 (tol/2)     0 (2 tol)      1 (tol/2)
  const std::vector<double> u{0.0, lo, lo, 0.05, hi, hi, hi, -0.02, hi, hi - 0.5e-9, hi - 2e-9, lo + 0.5e-9};
  const Saturation s = saturation(u, lo, hi, tol);
  EXPECT_EQ(s.samples, 8u);
  EXPECT_EQ(s.longest, 3u);  // u[4..6]; u[8..9] is 2, u[11] alone
  EXPECT_EQ(s.beyond, 0u);
  // A jump from one bound to the other continues the run.
  EXPECT_EQ(saturation(std::vector<double>{0, hi, lo, hi, lo, 0}, lo, hi, tol).longest, 4u);
  // tol = 0: only exact hits.
  EXPECT_EQ(saturation(u, lo, hi, 0.0).samples, 6u);
  // Nothing on a bound.
  const Saturation none = saturation(std::vector<double>{0, 0.01, -0.01}, lo, hi, tol);
  EXPECT_EQ(none.samples, 0u);
  EXPECT_EQ(none.longest, 0u);
}

TEST(Saturation, BeyondTheBoundsIsCountedApartAndBreaksARun) {
  const double lo = -1, hi = 2, tol = 1e-9;
  const std::vector<double> u{hi, hi, hi + 1e-6, hi, lo - 3, lo, lo + 2e-9};
  const Saturation s = saturation(u, lo, hi, tol);
  EXPECT_EQ(s.beyond, 2u);
  EXPECT_EQ(s.samples, 4u);
  EXPECT_EQ(s.longest, 2u);
}

TEST(Saturation, InfiniteBoundIsNoBound) {
  const std::vector<double> u{-1e308, 5, 5, 5};
  const Saturation s = saturation(u, -INFINITY, 5, 1e-9);
  EXPECT_EQ(s.samples, 3u);
  EXPECT_EQ(s.longest, 3u);
  EXPECT_EQ(s.beyond, 0u);
  EXPECT_EQ(saturation(u, -INFINITY, INFINITY, 1e-9).samples, 0u);
}

// Against a brute-force count on random series that visit both bounds: for every start, extend
// while on a bound.
TEST(Saturation, MatchesBruteForceOnRandomSeries) {
  std::uint64_t state = 12345;
  auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / 9007199254740992.0;  // [0, 1)
  };
  const double lo = -0.05, hi = 0.05, tol = 1e-9;
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<double> u(200);
    for (auto& v : u) {
      const double p = next();
      v = p < 0.3 ? hi : p < 0.5 ? lo : p < 0.55 ? hi + 1e-3 : lo + (hi - lo) * next();
    }
    auto on = [&](double v) { return v == lo || v == hi; };
    std::size_t samples = 0, longest = 0, beyond = 0;
    for (std::size_t a = 0; a < u.size(); ++a) {
      if (on(u[a])) ++samples;
      if (u[a] > hi) ++beyond;
      std::size_t b = a;
      while (b < u.size() && on(u[b])) ++b;
      longest = std::max(longest, b - a);
    }
    const Saturation s = saturation(u, lo, hi, tol);
    SCOPED_TRACE(trial);
    EXPECT_EQ(s.samples, samples);
    EXPECT_EQ(s.longest, longest);
    EXPECT_EQ(s.beyond, beyond);
  }
}

TEST(Saturation, RejectsBadInput) {
  const std::vector<double> u{0, 1};
  expect_invalid([&] { saturation({}, 0, 1, 1e-9); }, "u");
  expect_invalid([&] { saturation(std::vector<double>{0, NAN}, 0, 1, 1e-9); }, "u");
  expect_invalid([&] { saturation(std::vector<double>{0, INFINITY}, 0, 1, 1e-9); }, "u");
  expect_invalid([&] { saturation(u, NAN, 1, 1e-9); }, "lo");
  expect_invalid([&] { saturation(u, 0, NAN, 1e-9); }, "hi");
  expect_invalid([&] { saturation(u, 2, 1, 1e-9); }, "lo");
  expect_invalid([&] { saturation(u, 0, 1, -1e-9); }, "tol");
  expect_invalid([&] { saturation(u, 0, 1, NAN); }, "tol");
}
