#include "campaign/sampling.hpp"

#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace tsmpc::campaign {

double uniform01(std::mt19937_64& g) { return static_cast<double>(g() >> 11) * 0x1.0p-53; }

std::uint64_t uniform_below(std::mt19937_64& g, std::uint64_t n) {
  if (n == 0) throw std::invalid_argument("uniform_below: n must be >= 1");
  // Accept x < limit, the largest multiple of n that fits: every residue is equally often there.
  const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % n;
  for (;;) {
    const std::uint64_t x = g();
    if (x < limit) return x % n;
  }
}

namespace {
double value_at(const Factor& f, double u) {
  if (!f.values.empty()) {
    const auto L = f.values.size();
    return f.values[std::min<std::size_t>(L - 1, static_cast<std::size_t>(std::floor(u * double(L))))];
  }
  if (f.target.integer) {
    const double width = f.hi - f.lo + 1;
    return f.lo + std::min(width - 1, std::floor(u * width));
  }
  return f.lo + u * (f.hi - f.lo);
}
}  // namespace

std::vector<std::vector<double>> latin_hypercube(const std::vector<Factor>& factors, std::int64_t n,
                                                 std::uint64_t seed) {
  if (n < 1) throw std::invalid_argument("samples: must be >= 1, got " + std::to_string(n));
  std::mt19937_64 g(seed);
  std::vector<std::vector<double>> out(n, std::vector<double>(factors.size()));
  std::vector<std::int64_t> perm(n);
  for (std::size_t f = 0; f < factors.size(); ++f) {
    std::iota(perm.begin(), perm.end(), 0);
    for (std::int64_t i = n - 1; i >= 1; --i) {
      const auto j = static_cast<std::int64_t>(uniform_below(g, static_cast<std::uint64_t>(i) + 1));
      std::swap(perm[i], perm[j]);
    }
    for (std::int64_t s = 0; s < n; ++s) {
      const double u = (static_cast<double>(perm[s]) + uniform01(g)) / static_cast<double>(n);
      out[s][f] = value_at(factors[f], std::min(u, std::nextafter(1.0, 0.0)));
    }
  }
  return out;
}

std::vector<double> grid_levels(const Factor& f) {
  if (!f.values.empty()) return f.values;
  if (f.levels < 1) throw std::invalid_argument("factors." + f.name + ".levels: missing for a grid");
  std::vector<double> v(f.levels);
  for (int l = 0; l < f.levels; ++l)
    v[l] = f.levels == 1 ? f.lo : f.lo + (f.hi - f.lo) * static_cast<double>(l) / static_cast<double>(f.levels - 1);
  v.back() = f.hi;  // exact end despite rounding
  return v;
}

std::vector<std::vector<double>> full_grid(const std::vector<Factor>& factors) {
  std::vector<std::vector<double>> levels;
  std::int64_t n = 1;
  for (const auto& f : factors) {
    levels.push_back(grid_levels(f));
    n *= static_cast<std::int64_t>(levels.back().size());
  }
  std::vector<std::vector<double>> out(n, std::vector<double>(factors.size()));
  for (std::int64_t s = 0; s < n; ++s) {
    std::int64_t rest = s;
    for (std::size_t f = factors.size(); f-- > 0;) {
      const auto L = static_cast<std::int64_t>(levels[f].size());
      out[s][f] = levels[f][rest % L];
      rest /= L;
    }
  }
  return out;
}

std::vector<std::vector<double>> campaign_samples(const CampaignSpec& spec, std::int64_t samples) {
  if (spec.sampling == Sampling::Grid) return full_grid(spec.factors);
  // The sampling stream is its own: run seeds come from splitmix64 of the campaign seed.
  return latin_hypercube(spec.factors, samples, spec.seed);
}

}  // namespace tsmpc::campaign
