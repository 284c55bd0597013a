#include "tuning/membership_grid.hpp"

#include <algorithm>

namespace tsmpc::tuning {

using Eigen::VectorXd;

VectorXd product_memberships(const VectorXd& w) {
  const int p = static_cast<int>(w.size());
  VectorXd mu(1 << p);
  for (int j = 0; j < mu.size(); ++j) {
    double m = 1;
    for (int i = 0; i < p; ++i) m *= (j >> (p - 1 - i)) & 1 ? 1 - w[i] : w[i];
    mu[j] = m;
  }
  return mu;
}

VectorXd product_memberships(double a, double b) { return product_memberships(VectorXd{{a, b}}); }

long product_points(int p, int g, long cap) {
  long n = 1;
  for (int i = 0; i < p; ++i) {
    n *= g;
    if (n > cap) return cap + 1;
  }
  return n;
}

long simplex_points(int r, int N, long cap) {
  // C(N + r - 1, r - 1), built as a product of exact binomials C(N + k, k), k = 1..r-1.
  long c = 1;
  for (int k = 1; k < r; ++k) {
    c = c * (N + k) / k;
    if (c > cap) return cap + 1;
  }
  return c;
}

int coarsened_product_grid(int p, int g, long cap) {
  while (g > 2 && product_points(p, g, cap) > cap) --g;
  return g;
}

int coarsened_simplex_grid(int r, int N, long cap) {
  while (N > 1 && simplex_points(r, N, cap) > cap) --N;
  return N;
}

void for_each_simplex_point(int r, int N, const std::function<void(const VectorXd&)>& f) {
  VectorXd mu(r);
  std::function<void(int, int)> rec = [&](int i, int left) {
    if (i == r - 1) {
      mu[i] = static_cast<double>(left) / N;
      f(mu);
      return;
    }
    for (int k = 0; k <= left; ++k) {
      mu[i] = static_cast<double>(k) / N;
      rec(i + 1, left - k);
    }
  };
  rec(0, N);
}

MembershipGrid membership_grid(int premises, int r, int points, long cap) {
  MembershipGrid g;
  if (premises == 0) {
    g.per_premise = coarsened_simplex_grid(r, std::max(1, points - 1), cap);
    for_each_simplex_point(r, g.per_premise, [&](const VectorXd& mu) {
      g.mu.push_back(mu);
      g.weights.emplace_back();
    });
    return g;
  }
  const int n = coarsened_product_grid(premises, points, cap);
  g.per_premise = n;
  std::vector<int> idx(static_cast<std::size_t>(premises), 0);
  VectorXd w(premises);
  for (;;) {
    for (int i = 0; i < premises; ++i) w[i] = n > 1 ? static_cast<double>(idx[static_cast<std::size_t>(i)]) / (n - 1) : 0.5;
    g.mu.push_back(product_memberships(w));
    g.weights.push_back(w);
    int i = premises - 1;  // mixed-radix increment, the last premise fastest
    while (i >= 0 && ++idx[static_cast<std::size_t>(i)] == n) idx[static_cast<std::size_t>(i--)] = 0;
    if (i < 0) break;
  }
  return g;
}

}  // namespace tsmpc::tuning
