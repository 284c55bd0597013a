#include "netimpair/netimpair.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace tsmpc::netimpair {

std::optional<std::string> invalid(const ImpairConfig& c) {
  if (!std::isfinite(c.delay_ms) || c.delay_ms < 0) return "--delay-ms must be a finite value >= 0";
  if (!std::isfinite(c.jitter) || c.jitter < 0) return "--jitter must be a finite fraction >= 0";
  if (c.dist == Jitter::uniform && c.jitter > 1)
    return "--jitter " + std::to_string(c.jitter) + " > 1 with uniform jitter would ask for negative delays";
  if (!std::isfinite(c.loss_pct) || c.loss_pct < 0 || c.loss_pct >= 100) return "--loss must be a percentage in [0, 100)";
  return std::nullopt;
}

uint64_t Random::next() {
  uint64_t z = (s_ += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

double Random::normal() {
  if (spare_) {
    const double v = *spare_;
    spare_.reset();
    return v;
  }
  const double u1 = 1.0 - uniform();  // (0, 1]: log is finite
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  spare_ = r * std::sin(2.0 * M_PI * u2);
  return r * std::cos(2.0 * M_PI * u2);
}

Scheduler::Scheduler(const ImpairConfig& c) : c_(c), rng_(c.seed) {
  if (auto why = invalid(c)) throw std::invalid_argument(*why);
}

std::optional<int64_t> Scheduler::admit(int64_t now_ns) {
  // One loss draw per packet, always: the delays of a seed do not depend on the loss rate.
  const bool drop = 100.0 * rng_.uniform() < c_.loss_pct;
  double f = 1.0;
  if (c_.jitter > 0) {
    if (c_.dist == Jitter::uniform) {
      f += c_.jitter * (2.0 * rng_.uniform() - 1.0);
    } else {
      f += c_.jitter * rng_.normal();
    }
  }
  if (f < 0) {
    ++clipped_;
    f = 0;
  }
  if (drop) return std::nullopt;
  int64_t due = now_ns + static_cast<int64_t>(std::llround(c_.delay_ms * 1e6 * f));
  if (c_.fifo) due = std::max(due, last_due_);
  last_due_ = due;
  return due;
}

void HoldQueue::push(uint32_t id, int64_t arrived_ns, int64_t due_ns) { heap_.push({due_ns, seq_++, id, arrived_ns}); }

std::optional<int64_t> HoldQueue::next_due() const {
  if (heap_.empty()) return std::nullopt;
  return heap_.top().due;
}

std::vector<HoldQueue::Released> HoldQueue::pop_due(int64_t now_ns) {
  std::vector<Released> out;
  while (!heap_.empty() && heap_.top().due <= now_ns) {
    out.push_back({heap_.top().id, heap_.top().arrived, heap_.top().seq});
    heap_.pop();
  }
  return out;
}

std::vector<HoldQueue::Released> HoldQueue::pop_all() { return pop_due(INT64_MAX); }

double quantile_sorted(const std::vector<double>& s, double q) {
  if (s.empty()) throw std::invalid_argument("quantile of an empty sample");
  if (!(q >= 0 && q <= 1)) throw std::invalid_argument("quantile q must be in [0, 1]");
  const double h = (static_cast<double>(s.size()) - 1.0) * q;
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, s.size() - 1);
  return s[lo] + (h - static_cast<double>(lo)) * (s[hi] - s[lo]);
}

Summary summarize(std::vector<double> v) {
  Summary s;
  s.n = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  s.min = v.front();
  s.max = v.back();
  s.p50 = quantile_sorted(v, 0.5);
  s.p99 = quantile_sorted(v, 0.99);
  return s;
}

void Histogram::add(double x) {
  if (n_ == 0) {
    min_ = max_ = x;
  } else {
    min_ = std::min(min_, x);
    max_ = std::max(max_, x);
  }
  ++n_;
  sum_ += x;
  const double b = std::floor(std::max(x, 0.0) / bin_);
  if (b >= static_cast<double>(counts_.size())) {
    ++over_;
  } else {
    ++counts_[static_cast<std::size_t>(b)];
  }
}

double Histogram::quantile(double q) const {
  if (n_ == 0) throw std::invalid_argument("quantile of an empty histogram");
  const auto rank = std::max<uint64_t>(1, static_cast<uint64_t>(std::ceil(q * static_cast<double>(n_))));
  uint64_t seen = 0;
  for (std::size_t i = 0; i < counts_.size(); ++i) {
    seen += counts_[i];
    if (seen >= rank) return (static_cast<double>(i) + 0.5) * bin_;
  }
  return max_;  // in the overflow
}

Interval wilson95(uint64_t k, uint64_t n) { return wilson(k, n, 1.959963984540054); }

Interval wilson(uint64_t k, uint64_t n, double z) {
  if (n == 0 || k > n) throw std::invalid_argument("wilson needs 0 <= k <= n, n > 0");
  if (!(z > 0) || !std::isfinite(z)) throw std::invalid_argument("wilson needs a quantile z > 0");
  const double nn = static_cast<double>(n), p = static_cast<double>(k) / nn;
  const double c = (p + z * z / (2 * nn)) / (1 + z * z / nn);
  const double h = z / (1 + z * z / nn) * std::sqrt(p * (1 - p) / nn + z * z / (4 * nn * nn));
  return {std::max(0.0, c - h), std::min(1.0, c + h)};
}

}  // namespace tsmpc::netimpair
