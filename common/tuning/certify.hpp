#pragma once
// Stability certificate of the blended TSMPC loop in its unconstrained region (docs/tuning.md
// section 5). With the plant the membership blend of r augmented vertex models (A_i, B_i) and the
// command the blend of the r local unconstrained laws du = -K_j x (K_j = K_mpc of region j, the
// first move; the reference is a constant input and does not change stability), the loop is
//
//   x(k+1) = G(mu(k)) x(k),   G(mu) = sum_i sum_j mu_i mu_j G_ij,   G_ij = A_i - B_i K_j.
//
// The memberships mu(k) are treated as an arbitrary sequence in the unit simplex (a superset of
// the memberships the premises can produce). Conditions, from the most to the least conservative;
// each is an LMI in the Schur form Q_ij(P) = [[a^2 (P_i + P_j)/2, G_ij' P_l], [P_l G_ij, P_l]] > 0,
// for a decay rate a (V(k+1) <= a^2 V(k)):
//   1. quadratic, pairs:      one P, Q_ij > 0 for all r^2 pairs (G(mu) is a convex combination
//                             of the G_ij, and V is convex);
//   2. quadratic, Tanaka-Wang: one P, Q_ii > 0, Q_ij + Q_ji > 0 (i < j): Tanaka, Ikeda & Wang,
//                             IEEE Trans. Fuzzy Syst. 6(2), 1998 (discrete-time relaxed
//                             condition, (G_ij + G_ji)/2 stable in P);
//   3. quadratic, Tuan:       one P, Q_ii > 0, (2/(r-1)) Q_ii + Q_ij + Q_ji > 0 (i != j): the
//                             relaxation of double sums of Tuan, Apkarian, Narikiyo & Yamamoto,
//                             IEEE Trans. Fuzzy Syst. 9(2), 2001, applied to sum mu_i mu_j Q_ij;
//   4. membership-dependent:  V = x' P(mu(k)) x, P(mu) = sum_i mu_i P_i, for every l = 1..r:
//                             Q^l_ii > 0, (2/(r-1)) Q^l_ii + Q^l_ij + Q^l_ji > 0 with P_l the
//                             Lyapunov matrix at the vertex l of mu(k+1). The Schur form is linear
//                             in P(mu(k+1)), so its vertices cover every mu(k+1) independently of
//                             mu(k) (poly-quadratic stability, Daafouz & Bernussou, Syst. Control
//                             Lett. 43, 2001; for T-S models Guerra & Vermeiren, Automatica 40,
//                             2004); the double sum in mu(k) is relaxed as in 3.
// A condition holds when its LMIs are feasible at a = 1 with the a posteriori check below; the
// best a is then found by bisection. Every point DSDP returns is verified in double precision
// (smallest eigenvalue of every LMI matrix and of every P above a margin), never on DSDP's flag.
// When nothing holds, a periodic membership sequence along which the linear loop grows is
// searched; when none is found the verdict is "not certified (the conditions are only
// sufficient)". Set-up code; not real-time.
#include <Eigen/Dense>
#include <array>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "control/config.hpp"
#include "tuning/membership_grid.hpp"
#include "tuning/sdp.hpp"

namespace tsmpc::tuning {

/// The blended loop as data: r local models and r gains on the same n-dimensional state.
struct BlendedLoop {
  std::vector<Eigen::MatrixXd> A;  ///< A_i, n x n (here the augmented ZOH vertex models)
  std::vector<Eigen::MatrixXd> B;  ///< B_i, n x n_in
  std::vector<Eigen::MatrixXd> K;  ///< K_j, n_in x n (unconstrained gains, first move)
  /// p > 0: the memberships are products of p premises' weights in the vertex order of a model
  /// by sector nonlinearity (r = 2^p, product_memberships); the counterexample searches stay in
  /// that set. 0: any point of the simplex.
  int premises = 0;
  std::vector<std::string> premise_names;  ///< for the text (empty: z1..zp)

  int regions() const { return static_cast<int>(A.size()); }
  int states() const { return A.empty() ? 0 : static_cast<int>(A.front().rows()); }
  Eigen::MatrixXd G(int i, int j) const;                 ///< A_i - B_i K_j (0-based)
  Eigen::MatrixXd blend(const Eigen::VectorXd& mu) const;  ///< sum_ij mu_i mu_j G_ij
};

/// Throws TuningError naming what is wrong (sizes, non-finite entries, no regions).
void validate(const BlendedLoop& loop);

/// The loop of a configuration and a tuning: the augmented ZOH vertex models the controllers use
/// (make_local_problem) and K_mpc of each region at its (Nc, Np, lambda / output_weight), the
/// gain the local QP has when no constraint is active. Throws TuningError naming the region.
BlendedLoop blended_loop(const control::SystemConfig& cfg, const control::TuningSet& tuning);


enum class Condition { QuadraticPairs, QuadraticTanakaWang, QuadraticTuan, MembershipDependent };
inline constexpr std::array<Condition, 4> kConditions{Condition::QuadraticPairs, Condition::QuadraticTanakaWang,
                                                      Condition::QuadraticTuan, Condition::MembershipDependent};
const char* to_string(Condition c);  ///< e.g. "quadratic, all pairs"
const char* key_of(Condition c);     ///< e.g. "quadratic_pairs" (YAML/JSON keys)

struct CertifySettings {
  double alpha_tolerance = 1e-4;  ///< bisection of the decay rate stops when the bracket is narrower
  /// A posteriori check: lambda_min of every LMI matrix >= margin * max(1, ||matrix||_2), and
  /// lambda_min(P_k) >= margin (P_k <= I by normalisation).
  double margin = 1e-9;
  bool scale_states = true;   ///< diagonal similarity x = D z balancing sum_ij |G_ij| (powers of 2)
  bool bisect = true;         ///< false: only the test at a = 1 (no best decay rate)
  bool stop_at_first = false; ///< stop after the first (most conservative) condition that holds
  /// Search the counterexample before the LMIs and skip them when one exists (no condition can
  /// hold then: each covers every membership sequence). Faster; the LMIs' status is not reported.
  bool counterexample_first = false;
  /// The conditions tried, in this order (default: all four, most conservative first).
  std::vector<Condition> conditions{kConditions.begin(), kConditions.end()};
  int simplex_grid = 8;       ///< frozen-membership bound: simplex points with coordinates k / simplex_grid
  int frozen_grid = 21;       ///< counterexample search, constant memberships: points per premise (or simplex)
  int periodic_grid = 3;      ///< counterexample search, periodic sequences: points per premise
  int periodic_length = 4;    ///< longest period searched
  /// Optional second search (product memberships only; empty = off): periodic sequences whose
  /// lower-vertex weights change by at most these amounts per sample, one per premise, as
  /// rate-limited premises can make them (grid cells no larger than the steps, one cell per sample).
  std::vector<double> max_weight_step;
  int rate_limited_length = 5;  ///< longest period of the rate-limited search
  /// Every membership grid (simplex_grid, frozen_grid) is coarsened to at most this many points.
  long max_grid_points = 200000;
  /// The periodic searches shorten their grid, then their longest period, to examine at most
  /// this many sequences (the counts grow as points^length).
  long max_sequences = 2000000;
  SdpSettings sdp;            ///< DSDP options
};

/// Throws TuningError naming the setting.
void validate(const CertifySettings& s);

/// What one condition gave.
struct ConditionResult {
  Condition condition = Condition::QuadraticPairs;
  bool holds = false;  ///< feasible and verified at a = 1: V(k+1) < V(k) for every x != 0, mu(k), mu(k+1)
  /// No a below this can satisfy the condition: max spectral radius of the matrices it bounds
  /// (pairs: G_ij; Tanaka-Wang: G_ii, (G_ij + G_ji)/2; Tuan and membership-dependent: G(mu) on
  /// the simplex grid, which they bound for every constant mu).
  double alpha_lower_bound = 0;
  /// Best verified decay rate (NaN if not held; 1 when held without bisection).
  double alpha = std::numeric_limits<double>::quiet_NaN();
  double cond_p = std::numeric_limits<double>::quiet_NaN();  ///< max_k cond(P_k) at a = 1, original coordinates
  double cond_p_alpha = std::numeric_limits<double>::quiet_NaN();  ///< the same at the best a
  /// At a = 1: min over the LMI matrices of lambda_min / max(1, ||.||_2) (holds needs > margin).
  double lmi_min_eigenvalue = std::numeric_limits<double>::quiet_NaN();
  /// Independent sampled check of the held certificate at a = 1 (original coordinates): max over the
  /// simplex grid for mu(k) and the vertices for mu(k+1) of sqrt(lambda_max of
  /// P(mu)^-1/2 G(mu)' P(mu+) G(mu) P(mu)^-1/2), the observed contraction of sqrt(V); < 1 when held.
  double sampled_contraction = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::MatrixXd> P;        ///< Lyapunov matrices at a = 1, original coordinates (1 or r)
  std::vector<Eigen::MatrixXd> P_alpha;  ///< the same at the best a
  int variables = 0;       ///< LMI variables (symmetric entries of the P_k and the margin t)
  int blocks = 0;          ///< LMI blocks (including P_k >= t I and P_k <= I)
  int solves = 0;          ///< DSDP solves (1 at a = 1, then the bisection)
  int iterations = 0;      ///< DSDP iterations, all solves
  std::string stop_reason;     ///< DSDP's at a = 1
  std::string solution_type;   ///< DSDP's at a = 1
  double relative_gap = 0;     ///< DSDP's |P - D| / (1 + |D|) at a = 1
  double margin_t = 0;         ///< the optimal margin t at a = 1 (DSDP's objective)
  double seconds = 0;          ///< wall time of this condition
  std::string note;            ///< why it does not hold, or a remark
};

/// A membership sequence, repeated, along which the blended linear loop grows.
struct Counterexample {
  bool found = false;
  double growth_rate = 0;   ///< rho(G(mu_L-1) ... G(mu_0))^(1/L) per sample (> 1 when found)
  std::vector<Eigen::VectorXd> period;  ///< mu(0..L-1)
  std::vector<Eigen::VectorXd> premise_weights;  ///< lower-vertex weights of each mu (empty vectors on the simplex)
  long sequences = 0;        ///< sequences examined
  int longest = 0;           ///< longest period searched
  int frozen_points = 0;     ///< points per premise (or simplex spacing 1/N) of the constant memberships
  int periodic_points = 0;   ///< the same for the periodic sequences (the rate-limited search: 0)
  double best_rate = 0;      ///< the largest rate seen (the found one, or the best below 1)
};

struct CertifyResult {
  bool certified = false;
  int held = -1;  ///< index in `conditions` of the first (most conservative) condition that held
  double alpha = std::numeric_limits<double>::quiet_NaN();  ///< best decay rate over the held conditions
  std::vector<ConditionResult> conditions;  ///< in the order tried
  double max_rho_local = 0;   ///< max_j rho(G_jj), the SDI's radius
  double max_rho_pairs = 0;   ///< max_ij rho(G_ij)
  int worst_pair_i = 0, worst_pair_j = 0;  ///< 0-based, where max_rho_pairs is attained
  double max_rho_frozen = 0;  ///< max rho(G(mu)) over the simplex grid
  int simplex_grid = 0;       ///< its spacing 1/N: the setting, coarsened to max_grid_points
  std::vector<std::string> premise_names;  ///< the loop's (z1..zp when it names none)
  Eigen::VectorXd scaling;    ///< D of x = D z (ones when scaling is off)
  Counterexample counterexample;  ///< searched when not certified (or first, counterexample_first)
  /// The rate-limited search (max_weight_step), when not certified and enabled; `found` = grows.
  Counterexample rate_limited;
  bool rate_limited_searched = false;
  std::string verdict;        ///< one line, e.g. "certified: quadratic, Tuan et al. 2001; decay rate 0.97"
  double seconds = 0;
};

struct CertifyProgress {
  Condition condition = Condition::QuadraticPairs;
  int solve = 0;         ///< 1-based within the condition
  double alpha = 0;      ///< tested
  bool verified = false; ///< feasible and verified at that alpha
  double lo = 0, hi = 0; ///< bisection bracket after this solve
  double elapsed_s = 0;
};

CertifyResult certify(const BlendedLoop& loop, const CertifySettings& s = {},
                      const std::function<void(const CertifyProgress&)>& progress = {});

/// The multi-line text `tsmpc-tune certify` prints.
std::string certificate_text(const CertifyResult& r);

/// Diagonal similarity D (powers of 2) that balances the row and column norms of sum_ij |G_ij|
/// (Osborne / Parlett-Reinsch iteration), x = D z, G_z = D^-1 G D.
Eigen::VectorXd balancing_scaling(const BlendedLoop& loop);

}  // namespace tsmpc::tuning
