#include "metrics/indexes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace tsmpc::metrics {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

[[noreturn]] void bad(const char* fn, const char* arg, const char* why) {
  throw std::invalid_argument(std::string(fn) + ": argument '" + arg + "' " + why);
}

void require_finite(const char* fn, const char* arg, double v) {
  if (!std::isfinite(v)) bad(fn, arg, "must be finite");
}

void require_signal(const char* fn, const char* arg, std::span<const double> v) {
  if (v.empty()) bad(fn, arg, "must not be empty");
  for (std::size_t k = 0; k < v.size(); ++k)
    if (!std::isfinite(v[k]))
      bad(fn, arg, ("has a non-finite sample at index " + std::to_string(k)).c_str());
}

void require_ts(const char* fn, double Ts) {
  if (!std::isfinite(Ts) || Ts <= 0) bad(fn, "Ts", "must be finite and > 0");
}

// Time at which the segment from (k-1, a) to (k, b) reaches level; a < level <= b or the reverse.
double crossing(std::size_t k, double a, double b, double level, double Ts) {
  const double frac = (level - a) / (b - a);
  return (static_cast<double>(k - 1) + frac) * Ts;
}

// First time s reaches level from below (s(0) >= level gives 0).
double first_reach(const std::vector<double>& s, double level, double Ts) {
  if (s[0] >= level) return 0;
  for (std::size_t k = 1; k < s.size(); ++k)
    if (s[k] >= level) return crossing(k, s[k - 1], s[k], level, Ts);
  return kNaN;
}

}  // namespace

StepIndexes step_indexes(std::span<const double> y, double Ts, double y0, double r, double band) {
  constexpr const char* fn = "step_indexes";
  require_signal(fn, "y", y);
  require_ts(fn, Ts);
  require_finite(fn, "y0", y0);
  require_finite(fn, "r", r);
  if (r == y0) bad(fn, "r", "must differ from y0 (no step)");
  if (!std::isfinite(band) || band <= 0 || band >= 1) bad(fn, "band", "must be in (0, 1)");

  const double step = r - y0;
  std::vector<double> s(y.size());
  std::transform(y.begin(), y.end(), s.begin(), [&](double v) { return (v - y0) / step; });

  StepIndexes out{};
  const double t10 = first_reach(s, 0.1, Ts);
  const double t90 = first_reach(s, 0.9, Ts);
  out.rose = !std::isnan(t90);
  out.rise_time = out.rose ? t90 - t10 : kNaN;  // t10 exists whenever t90 does

  // Last sample outside the band; the response settles when that is not the last sample.
  const auto outside = [&](double v) { return std::abs(v - 1.0) > band; };
  std::size_t last_out = s.size();
  for (std::size_t k = s.size(); k-- > 0;)
    if (outside(s[k])) {
      last_out = k;
      break;
    }
  if (last_out == s.size()) {
    out.settled = true;
    out.settling_time = 0;
  } else if (last_out + 1 == s.size()) {
    out.settled = false;
    out.settling_time = kNaN;
  } else {
    out.settled = true;
    const double a = s[last_out], b = s[last_out + 1];
    const double edge = a > 1.0 ? 1.0 + band : 1.0 - band;  // the band edge it came through
    out.settling_time = crossing(last_out + 1, a, b, edge, Ts);
  }

  const double peak = *std::max_element(s.begin(), s.end());
  out.overshoot_pct = 100.0 * std::max(0.0, peak - 1.0);
  out.static_error = std::abs(r - y.back());
  return out;
}

ControlIndexes control_indexes(std::span<const double> u, double Ts, double u_prev0) {
  constexpr const char* fn = "control_indexes";
  require_signal(fn, "u", u);
  require_ts(fn, Ts);
  require_finite(fn, "u_prev0", u_prev0);

  const double n = static_cast<double>(u.size());
  double sum = 0, sum_sq = 0, sum_du_sq = 0, prev = u_prev0;
  for (double v : u) {
    sum += v;
    sum_sq += v * v;
    sum_du_sq += (v - prev) * (v - prev);
    prev = v;
  }
  // Two-pass variance: the one-pass formula cancels badly for a large offset (a trimmed input).
  const double mean = sum / n;
  double var = 0;
  for (double v : u) var += (v - mean) * (v - mean);
  return {var / n, Ts * sum_sq, Ts * sum_du_sq};
}

double stability_degree_index(std::span<const double> spectral_radii) {
  constexpr const char* fn = "stability_degree_index";
  require_signal(fn, "spectral_radii", spectral_radii);
  for (double rho : spectral_radii)
    if (rho < 0) bad(fn, "spectral_radii", "must be >= 0 (spectral radii are moduli)");
  return 100.0 * (1.0 - *std::max_element(spectral_radii.begin(), spectral_radii.end()));
}

Summary summarize(std::span<const double> samples) {
  constexpr const char* fn = "summarize";
  require_signal(fn, "samples", samples);
  std::vector<double> v(samples.begin(), samples.end());
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  const double median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  // Nearest rank: ceil(0.99 n), computed in integers so n = 100 gives exactly rank 99.
  const std::size_t rank = std::max<std::size_t>(1, (99 * n + 99) / 100);
  double sum = 0;
  for (double x : v) sum += x;
  return {median, v[rank - 1], v.back(), sum / static_cast<double>(n), n};
}

Saturation saturation(std::span<const double> u, double lo, double hi, double tol) {
  constexpr const char* fn = "saturation";
  require_signal(fn, "u", u);
  if (std::isnan(lo)) bad(fn, "lo", "must not be NaN");
  if (std::isnan(hi)) bad(fn, "hi", "must not be NaN");
  if (lo > hi) bad(fn, "lo", "must not exceed hi");
  if (!std::isfinite(tol) || tol < 0) bad(fn, "tol", "must be finite and >= 0");
  Saturation s{0, 0, 0};
  std::size_t run = 0;
  for (const double v : u) {
    // |v - b| <= tol is false for an infinite b, so an absent bound never counts.
    const bool on = std::abs(v - lo) <= tol || std::abs(v - hi) <= tol;
    if (on) {
      ++s.samples;
      s.longest = std::max(s.longest, ++run);
    } else {
      run = 0;
      if (v < lo - tol || v > hi + tol) ++s.beyond;
    }
  }
  return s;
}

}  // namespace tsmpc::metrics
