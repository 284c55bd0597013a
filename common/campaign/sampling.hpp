#pragma once
// The samples of a campaign: one vector of factor values (factor order) per sample index.
// Deterministic on every machine and standard library: std::mt19937_64 (its output sequence is
// fixed by the C++ standard) and our own conversions of its bits (std distributions are
// implementation-defined).
//
// Latin hypercube (seeded): for N samples each factor's [0, 1) is cut into N strata of width
// 1/N; factor f puts sample s in stratum pi_f(s), a uniformly random permutation, at a uniform
// position inside it: u = (pi_f(s) + U) / N. Draw order: factor by factor in file order, first
// the permutation (Fisher-Yates, i = N-1 .. 1, j uniform in 0..i), then U for s = 0..N-1.
//   range [lo, hi]:            lo + u (hi - lo)
//   integer range [lo, hi]:    lo + floor(u (hi - lo + 1))   (each integer equally likely)
//   values [v0, ..., vL-1]:    v_floor(u L)                  (each level equally likely)
// Full grid: the Cartesian product of every factor's levels (values, or `levels` evenly spaced
// points lo + (hi - lo) l / (levels - 1)), the first factor varying slowest.
#include <cstdint>
#include <random>
#include <vector>

#include "campaign/spec.hpp"

namespace tsmpc::campaign {

/// A uniform double in [0, 1): the top 53 bits of one output.
double uniform01(std::mt19937_64& g);
/// A uniform integer in 0..n-1 (n >= 1), by rejection of the top partial range (unbiased).
std::uint64_t uniform_below(std::mt19937_64& g, std::uint64_t n);

/// samples[s][f] = the value of factor f in sample s. Throws std::invalid_argument for n < 1.
std::vector<std::vector<double>> latin_hypercube(const std::vector<Factor>& factors, std::int64_t n,
                                                 std::uint64_t seed);
std::vector<std::vector<double>> full_grid(const std::vector<Factor>& factors);
/// The levels of one factor on a grid.
std::vector<double> grid_levels(const Factor& f);

/// The campaign's samples (lhs with `samples`, or the grid).
std::vector<std::vector<double>> campaign_samples(const CampaignSpec& spec, std::int64_t samples);

}  // namespace tsmpc::campaign
