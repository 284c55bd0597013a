#pragma once
// The membership points the certificate samples: the product set of p premises' weights (the
// memberships a T-S model by sector nonlinearity can produce, docs/models.md) on a grid of g
// points per premise, and the unit simplex of r memberships on a grid of spacing 1/N. Both grow
// exponentially (g^p points; C(N + r - 1, r - 1) for the simplex, 490,314 at r = 16, N = 8), so
// every grid is coarsened to a stated number of points before it is built. Set-up code.
#include <Eigen/Core>
#include <functional>
#include <vector>

namespace tsmpc::tuning {

/// Memberships of the product set at the premises' lower-vertex weights w (F0 of each premise):
/// mu_j = prod_i (w_i or 1 - w_i), premise 1 the most significant bit of j, lower before upper.
Eigen::VectorXd product_memberships(const Eigen::VectorXd& lower_weights);
/// The two-premise case, (ab, a(1-b), (1-a)b, (1-a)(1-b)).
Eigen::VectorXd product_memberships(double a, double b);

/// The number of points of a g-per-premise grid of p premises, saturating at `cap` + 1.
long product_points(int p, int g, long cap);
/// The number of simplex points of r coordinates k / N, saturating at `cap` + 1.
long simplex_points(int r, int N, long cap);
/// The largest g' <= g (at least 2) whose grid has at most `cap` points.
int coarsened_product_grid(int p, int g, long cap);
/// The largest N' <= N (at least 1) whose simplex grid has at most `cap` points.
int coarsened_simplex_grid(int r, int N, long cap);

/// Calls f with every simplex point of r coordinates k / N, in lexicographic order.
void for_each_simplex_point(int r, int N, const std::function<void(const Eigen::VectorXd&)>& f);

/// A grid of memberships with, for the product set, each point's lower-vertex weights.
struct MembershipGrid {
  std::vector<Eigen::VectorXd> mu;
  std::vector<Eigen::VectorXd> weights;  ///< lower-vertex weights of each point; empty vectors on the simplex
  int per_premise = 0;                   ///< points per premise (product set), or N (simplex)
};

/// `premises` > 0: the product grid of `points` per premise (coarsened to `cap`); 0: the simplex
/// of r memberships with spacing 1 / (points - 1) (coarsened to `cap`).
MembershipGrid membership_grid(int premises, int r, int points, long cap);

}  // namespace tsmpc::tuning
