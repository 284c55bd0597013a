// Performance indexes of the paper (section IV-C), per output channel, as defined in the
// project reference tuning-and-metrics.md section 3. All functions are pure and throw
// std::invalid_argument, naming the argument, on bad input (empty, non-finite, Ts <= 0, r == y0).
#pragma once

#include <cstddef>
#include <span>

namespace tsmpc::metrics {

// Step-response indexes of y(k), k = 0..N-1 at t = k*Ts, for a reference step y0 -> r at t = 0.
// Everything is measured on the normalised response s = (y - y0)/(r - y0), so steps down work
// the same as steps up.
//  rise_time     t(s first reaches 0.9) - t(s first reaches 0.1), each crossing time linearly
//                interpolated between the two samples that bracket it (MATLAB stepinfo's
//                10-90 % RiseTime). NaN and rose = false when s never reaches 0.9.
//  settling_time the time of the last exit from the band |s - 1| <= band, i.e. the entry into
//                the band after which the response stays in it until the end of the record;
//                the exit instant is interpolated linearly between the last sample outside and
//                the first one inside. The band is centred on the REFERENCE r (not y(end), unlike
//                stepinfo's default), with half-width band*|r - y0|. 0 if every sample is in the
//                band; NaN and settled = false if the last sample is outside (never settles
//                within the record).
//  overshoot_pct 100*max(0, max_k s(k) - 1): peak beyond r in % of the step, 0 if none.
//  static_error  |r - y(N-1)| in output units.
struct StepIndexes {
  double rise_time, settling_time, overshoot_pct, static_error;
  bool rose, settled;
};

StepIndexes step_indexes(std::span<const double> y, double Ts, double y0, double r,
                         double band = 0.02);

// Control-signal indexes of u(k), k = 0..N-1:
//  varu population variance (1/N) sum (u - mean)^2
//  cse  Ts * sum u(k)^2
//  cee  Ts * sum du(k)^2, du(k) = u(k) - u(k-1) with u(-1) = u_prev0 (the input held before
//       the run; 0 by default, so the first move from rest counts).
struct ControlIndexes {
  double varu, cse, cee;
};

ControlIndexes control_indexes(std::span<const double> u, double Ts, double u_prev0 = 0);

// SDI (%) = 100 * (1 - max_j rho_j) for the spectral radii rho_j >= 0 of the local closed loops
// A_j - B_j K_mpc,j. Negative when some loop is unstable (rho >= 1 gives SDI <= 0): reported, not
// clamped.
double stability_degree_index(std::span<const double> spectral_radii);

// Timing summary (e.g. QP solve times). median: the middle sample, or the mean of the two
// middle ones for even n; p99: nearest rank, the ceil(0.99 n)-th smallest sample (always an
// observed value); max; arithmetic mean; n samples.
struct Summary {
  double median, p99, max, mean;
  std::size_t n;
};

Summary summarize(std::span<const double> samples);

// Samples of an input signal u(k) on its bounds [lo, hi]. A sample is on a bound when
// |u - lo| <= tol or |u - hi| <= tol, beyond the bounds when u < lo - tol or u > hi + tol.
//  samples  samples on a bound (either one)
//  longest  the longest run of consecutive samples on a bound; a jump from one bound to the other
//           between consecutive samples continues the run (the input is saturated throughout)
//  beyond   samples beyond the bounds (a violated constraint; neither on a bound nor counted in a run)
// lo = -inf or hi = +inf: no bound on that side. Throws on an empty or non-finite u, NaN bounds,
// lo > hi, or tol negative or non-finite.
struct Saturation {
  std::size_t samples, longest, beyond;
};

Saturation saturation(std::span<const double> u, double lo, double hi, double tol);

}  // namespace tsmpc::metrics
