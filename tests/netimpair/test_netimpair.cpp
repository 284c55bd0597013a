// The impairer's decisions against their distributions (moments within 4 standard errors), the
// hold queue's order, the quantiles against hand values and the Wilson interval against
// Newcombe (1998), Table I, and its defining equation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "netimpair/netimpair.hpp"

namespace ni = tsmpc::netimpair;

namespace {

struct Moments {
  double mean, var, min, max;
};
Moments moments(const std::vector<double>& v) {
  const double n = static_cast<double>(v.size());
  const double m = std::accumulate(v.begin(), v.end(), 0.0) / n;
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return {m, s / (n - 1), *std::min_element(v.begin(), v.end()), *std::max_element(v.begin(), v.end())};
}

std::vector<double> delays_ms(ni::ImpairConfig c, int n, int* dropped = nullptr) {
  ni::Scheduler s(c);
  std::vector<double> d;
  int lost = 0;
  for (int i = 0; i < n; ++i) {
    const int64_t t = int64_t{1000000} * i;
    if (auto due = s.admit(t)) {
      d.push_back(static_cast<double>(*due - t) * 1e-6);
    } else {
      ++lost;
    }
  }
  if (dropped) *dropped = lost;
  return d;
}

}  // namespace

TEST(NetImpair, UniformAndNormalDrawsHaveTheirMoments) {
  ni::Random r(7);
  const int n = 200000;
  std::vector<double> u(n), z(n);
  for (auto& x : u) x = r.uniform();
  for (auto& x : z) x = r.normal();
  const auto mu = moments(u), mz = moments(z);
  EXPECT_NEAR(mu.mean, 0.5, 4 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(mu.var, 1.0 / 12, 4 * std::sqrt(1.0 / 180 / n));  // var of (U - 1/2)^2 is 1/180
  EXPECT_GE(mu.min, 0.0);
  EXPECT_LT(mu.max, 1.0);
  EXPECT_NEAR(mz.mean, 0.0, 4 / std::sqrt(n));
  EXPECT_NEAR(mz.var, 1.0, 4 * std::sqrt(2.0 / n));
  // The tail of a normal: P(|Z| > 2) = 0.0455.
  const double tail = static_cast<double>(std::count_if(z.begin(), z.end(), [](double x) { return std::abs(x) > 2; })) / n;
  EXPECT_NEAR(tail, 0.0455, 4 * std::sqrt(0.0455 * 0.9545 / n));
}

TEST(NetImpair, UniformJitterSpansDelayPlusMinusItsFraction) {
  const int n = 100000;
  const auto d = delays_ms({.delay_ms = 5, .jitter = 0.2, .seed = 3}, n);
  ASSERT_EQ(d.size(), static_cast<std::size_t>(n));
  const auto m = moments(d);
  const double half = 5 * 0.2, var = half * half / 3;  // U(5 - 1, 5 + 1)
  EXPECT_NEAR(m.mean, 5.0, 4 * std::sqrt(var / n));
  EXPECT_NEAR(m.var, var, 4 * std::sqrt(var * var * 0.8 / n));  // var of the squared deviation: (h^4/5 - h^4/9) = 4/5 var^2
  EXPECT_GE(m.min, 4.0 - 1e-6);
  EXPECT_LE(m.max, 6.0 + 1e-6);
}

TEST(NetImpair, NormalJitterHasSigmaDelayTimesFraction) {
  const int n = 100000;
  ni::ImpairConfig c{.delay_ms = 2, .jitter = 0.3, .dist = ni::Jitter::normal, .seed = 11};
  const auto d = delays_ms(c, n);
  const auto m = moments(d);
  const double sd = 0.6;
  EXPECT_NEAR(m.mean, 2.0, 4 * sd / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(m.var), sd, 4 * sd / std::sqrt(2.0 * n));
  // 1 + 0.3 Z < 0 has probability Phi(-10/3) = 4.29e-4: some of 1e5 draws are held 0 and counted.
  ni::Scheduler s(c);
  for (int i = 0; i < n; ++i) s.admit(i);
  EXPECT_NEAR(static_cast<double>(s.clipped()), 4.29e-4 * n, 4 * std::sqrt(4.29e-4 * n));
}

TEST(NetImpair, LossIsBernoulliAndLeavesTheDelaysOfASeedAlone) {
  const int n = 100000;
  int dropped = 0;
  const auto lossy = delays_ms({.delay_ms = 5, .jitter = 0.2, .loss_pct = 5, .seed = 5}, n, &dropped);
  EXPECT_NEAR(dropped, 0.05 * n, 4 * std::sqrt(0.05 * 0.95 * n));
  // The same seed without loss: the packets that survived got the same delays.
  ni::Scheduler a({.delay_ms = 5, .jitter = 0.2, .loss_pct = 5, .seed = 5}), b({.delay_ms = 5, .jitter = 0.2, .seed = 5});
  for (int i = 0; i < 1000; ++i) {
    const auto da = a.admit(i), db = b.admit(i);
    ASSERT_TRUE(db);
    if (da) {
      EXPECT_EQ(*da, *db) << i;
    }
  }
}

TEST(NetImpair, JitterReordersUnlessFifo) {
  // 1 ms apart with 5 ms +- 1.5 ms: arrival order is often broken, never with fifo.
  for (bool fifo : {false, true}) {
    ni::Scheduler s({.delay_ms = 5, .jitter = 0.3, .fifo = fifo, .seed = 2});
    ni::HoldQueue q;
    for (uint32_t i = 0; i < 2000; ++i) q.push(i, 0, *s.admit(int64_t{1000000} * i));
    const auto out = q.pop_all();
    ASSERT_EQ(out.size(), 2000u);
    std::size_t inversions = 0;
    for (std::size_t i = 1; i < out.size(); ++i) inversions += out[i].id < out[i - 1].id;
    if (fifo) {
      EXPECT_EQ(inversions, 0u);
    } else {
      EXPECT_GT(inversions, 200u);
    }
  }
}

TEST(NetImpair, HoldQueueReleasesByDueThenArrival) {
  ni::HoldQueue q;
  EXPECT_FALSE(q.next_due());
  q.push(10, 0, 300);
  q.push(11, 1, 100);
  q.push(12, 2, 300);
  q.push(13, 3, 200);
  EXPECT_EQ(*q.next_due(), 100);
  EXPECT_TRUE(q.pop_due(99).empty());
  auto r = q.pop_due(200);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].id, 11u);
  EXPECT_EQ(r[1].id, 13u);
  EXPECT_EQ(r[1].arrived_ns, 3);
  r = q.pop_due(1000);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].id, 10u);  // equal due times: arrival order
  EXPECT_EQ(r[1].id, 12u);
  EXPECT_EQ(q.size(), 0u);
}

TEST(NetImpair, InvalidConfigsAreNamed) {
  EXPECT_NE(ni::invalid({.delay_ms = -1})->find("--delay-ms"), std::string::npos);
  EXPECT_NE(ni::invalid({.delay_ms = NAN})->find("--delay-ms"), std::string::npos);
  EXPECT_NE(ni::invalid({.jitter = 1.5})->find("--jitter"), std::string::npos);
  EXPECT_FALSE(ni::invalid({.jitter = 1.5, .dist = ni::Jitter::normal}));
  EXPECT_NE(ni::invalid({.loss_pct = 100})->find("--loss"), std::string::npos);
  EXPECT_NE(ni::invalid({.loss_pct = -0.1})->find("--loss"), std::string::npos);
  EXPECT_THROW(ni::Scheduler({.loss_pct = 200}), std::invalid_argument);
}

TEST(NetImpair, QuantilesAndSummary) {
  std::vector<double> v{10, 1, 9, 2, 8, 3, 7, 4, 6, 5};
  const auto s = ni::summarize(v);
  EXPECT_EQ(s.n, 10u);
  EXPECT_DOUBLE_EQ(s.mean, 5.5);
  EXPECT_DOUBLE_EQ(s.p50, 5.5);             // between the 5th and 6th
  EXPECT_NEAR(s.p99, 9.91, 1e-12);          // 9 + 0.91 (10 - 9): h = 9 * 0.99 = 8.91
  EXPECT_DOUBLE_EQ(s.min, 1);
  EXPECT_DOUBLE_EQ(s.max, 10);
  EXPECT_DOUBLE_EQ(ni::quantile_sorted({4.0}, 0.99), 4.0);
  EXPECT_THROW(ni::quantile_sorted({}, 0.5), std::invalid_argument);
}

TEST(NetImpair, HistogramQuantilesWithinABin) {
  ni::Histogram h(0.01, 1000);  // 10 us bins to 10 ms
  std::vector<double> v;
  ni::Random r(9);
  for (int i = 0; i < 50000; ++i) {
    v.push_back(4 + 2 * r.uniform());
    h.add(v.back());
  }
  h.add(20.0);  // beyond the bins: counted as overflow
  v.push_back(20.0);
  std::sort(v.begin(), v.end());
  EXPECT_EQ(h.count(), 50001u);
  EXPECT_EQ(h.overflow(), 1u);
  EXPECT_DOUBLE_EQ(h.max(), 20.0);
  for (double q : {0.01, 0.5, 0.99}) EXPECT_NEAR(h.quantile(q), ni::quantile_sorted(v, q), 0.01) << q;
  EXPECT_NEAR(h.mean(), std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()), 1e-9);
}

TEST(NetImpair, Wilson95MatchesNewcombe1998) {
  struct Row {
    uint64_t k, n;
    double lo, hi;
  };
  // Newcombe, Statistics in Medicine 17 (1998) 857-872, Table I, method 3.
  for (const Row& r : {Row{81, 263, 0.2553, 0.3662}, Row{15, 148, 0.0624, 0.1605}, Row{0, 20, 0.0, 0.1611},
                       Row{1, 29, 0.0061, 0.1718}}) {
    const auto i = ni::wilson95(r.k, r.n);
    EXPECT_NEAR(i.lo, r.lo, 5e-5) << r.k << "/" << r.n;
    EXPECT_NEAR(i.hi, r.hi, 5e-5) << r.k << "/" << r.n;
    // Its bounds solve (p_hat - p)^2 = z^2 p (1 - p) / n.
    const double z = 1.959963984540054, ph = static_cast<double>(r.k) / static_cast<double>(r.n);
    for (double p : {i.lo, i.hi})
      EXPECT_NEAR((ph - p) * (ph - p), z * z * p * (1 - p) / static_cast<double>(r.n), 1e-12);
  }
  EXPECT_THROW(ni::wilson95(3, 2), std::invalid_argument);
  // Another quantile (the multihost tests' z = 4.417173, two-sided 1e-5): the same defining
  // equation, an interval that holds the 95 % one, and a refused z.
  const double z = 4.417173;
  for (const auto [k, n] : {std::pair<uint64_t, uint64_t>{200, 4000}, {3, 1200}, {0, 50}}) {
    const auto w = ni::wilson(k, n, z), w95 = ni::wilson95(k, n);
    const double ph = static_cast<double>(k) / static_cast<double>(n);
    for (double p : {w.lo, w.hi})
      if (p > 0) EXPECT_NEAR((ph - p) * (ph - p), z * z * p * (1 - p) / static_cast<double>(n), 1e-12);
    if (k > 0) EXPECT_LT(w.lo, w95.lo) << k << "/" << n;
    else EXPECT_NEAR(w.lo, 0.0, 1e-15);
    EXPECT_GT(w.hi, w95.hi) << k << "/" << n;
  }
  EXPECT_THROW(ni::wilson(1, 10, 0.0), std::invalid_argument);
  EXPECT_THROW(ni::wilson(1, 10, std::nan("")), std::invalid_argument);
}
