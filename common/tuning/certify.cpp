#include "tuning/certify.hpp"
#include "tuning/report.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "control/prediction.hpp"
#include "tuning/analytical.hpp"

namespace tsmpc::tuning {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using Clock = std::chrono::steady_clock;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }


double lambda_min(const MatrixXd& S) {
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(S, Eigen::EigenvaluesOnly).eigenvalues()(0);
}

double cond_spd(const MatrixXd& S) {
  const VectorXd e = Eigen::SelfAdjointEigenSolver<MatrixXd>(S, Eigen::EigenvaluesOnly).eigenvalues();
  return e(0) > 0 ? e(e.size() - 1) / e(0) : std::numeric_limits<double>::infinity();
}

/// The simplex grid's spacing 1/N the bounds and the sampled check use.
int simplex_n(const BlendedLoop& loop, const CertifySettings& s) {
  return coarsened_simplex_grid(loop.regions(), s.simplex_grid, s.max_grid_points);
}

/// Sum over L = 2..length of n^L, saturating above cap.
long periodic_sequences(long n, int length, long cap) {
  long total = 0, power = n;
  for (int L = 2; L <= length; ++L) {
    if (power > cap / std::max(1L, n)) return cap + 1;
    power *= n;
    total += power;
    if (total > cap) return cap + 1;
  }
  return total;
}

// ---------------------------------------------------------------------------------------------
// The LMIs of one condition at one decay rate, in the scaled coordinates.

/// sum_t coef_t Q_{i_t j_t}(P) with the (2,2) Lyapunov matrix P_l.
struct Term {
  double coef;
  int i, j;
};
struct Combination {
  int l = 0;  ///< index of the P in the off-diagonal and (2,2) blocks
  std::vector<Term> terms;
};

/// The combinations whose positivity the condition requires (Schur form, see certify.hpp).
std::vector<Combination> combinations(Condition c, int r) {
  std::vector<Combination> out;
  auto relaxed = [&](int l, bool tuan) {
    for (int i = 0; i < r; ++i) out.push_back({l, {{1.0, i, i}}});
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < r; ++j) {
        if (i == j) continue;
        if (tuan) {
          out.push_back({l, {{2.0 / (r - 1), i, i}, {1.0, i, j}, {1.0, j, i}}});
        } else if (i < j) {
          out.push_back({l, {{1.0, i, j}, {1.0, j, i}}});
        }
      }
  };
  switch (c) {
    case Condition::QuadraticPairs:
      for (int i = 0; i < r; ++i)
        for (int j = 0; j < r; ++j) out.push_back({0, {{1.0, i, j}}});
      break;
    case Condition::QuadraticTanakaWang: relaxed(0, false); break;
    case Condition::QuadraticTuan: relaxed(0, true); break;
    case Condition::MembershipDependent:
      for (int l = 0; l < r; ++l) relaxed(l, true);
      break;
  }
  return out;
}

int lyapunov_count(Condition c, int r) { return c == Condition::MembershipDependent ? r : 1; }

struct Program {
  LmiProgram lmi;
  int n = 0, nP = 0, nn = 0, t_var = 0;
  int first_p_block = 0;  ///< blocks [first_p_block, end) are P_k >= tI and I - P_k >= 0
};

int sym_index(int a, int b) { return a >= b ? a * (a + 1) / 2 + b : b * (b + 1) / 2 + a; }

MatrixXd basis(int n, int a, int b) {
  MatrixXd E = MatrixXd::Zero(n, n);
  E(a, b) = 1.0;
  E(b, a) = 1.0;
  return E;
}

Program build_program(Condition cond, const std::vector<std::vector<MatrixXd>>& G, double alpha) {
  const int r = static_cast<int>(G.size());
  const int n = static_cast<int>(G[0][0].rows());
  Program p;
  p.n = n;
  p.nP = lyapunov_count(cond, r);
  p.nn = n * (n + 1) / 2;
  p.t_var = p.nP * p.nn;
  p.lmi.variables = p.t_var + 1;
  const double a2 = alpha * alpha;
  for (const Combination& cb : combinations(cond, r)) {
    LmiBlock blk;
    blk.size = 2 * n;
    for (int k = 0; k < p.nP; ++k) {
      bool involved = cb.l == k;
      for (const Term& t : cb.terms) involved = involved || (p.nP > 1 ? (t.i == k || t.j == k) : true);
      if (!involved) continue;
      for (int a = 0; a < n; ++a)
        for (int b = 0; b <= a; ++b) {
          const MatrixXd E = basis(n, a, b);
          MatrixXd M = MatrixXd::Zero(2 * n, 2 * n);
          for (const Term& t : cb.terms) {
            // (1,1) block a^2 (P_i + P_j) / 2: with one P it is a^2 P.
            const double w = p.nP > 1 ? 0.5 * ((t.i == k) + (t.j == k)) : 1.0;
            if (w != 0.0) M.topLeftCorner(n, n) += t.coef * a2 * w * E;
            if (cb.l == k) {
              const MatrixXd EG = E * G[static_cast<std::size_t>(t.i)][static_cast<std::size_t>(t.j)];
              M.bottomLeftCorner(n, n) += t.coef * EG;
              M.topRightCorner(n, n) += t.coef * EG.transpose();
              M.bottomRightCorner(n, n) += t.coef * E;
            }
          }
          blk.add(k * p.nn + sym_index(a, b), M);
        }
    }
    blk.add(p.t_var, -MatrixXd::Identity(2 * n, 2 * n));
    p.lmi.blocks.push_back(std::move(blk));
  }
  p.first_p_block = static_cast<int>(p.lmi.blocks.size());
  for (int k = 0; k < p.nP; ++k) {
    LmiBlock lo, hi;  // P_k - t I >= 0 and I - P_k >= 0 (normalisation: the LMIs are homogeneous in P)
    lo.size = hi.size = n;
    hi.constant = MatrixXd::Identity(n, n);
    for (int a = 0; a < n; ++a)
      for (int b = 0; b <= a; ++b) {
        const MatrixXd E = basis(n, a, b);
        lo.add(k * p.nn + sym_index(a, b), E);
        hi.add(k * p.nn + sym_index(a, b), -E);
      }
    lo.add(p.t_var, -MatrixXd::Identity(n, n));
    p.lmi.blocks.push_back(std::move(lo));
    p.lmi.blocks.push_back(std::move(hi));
  }
  p.lmi.objective = VectorXd::Zero(p.lmi.variables);
  p.lmi.objective[p.t_var] = 1.0;  // max t: the largest margin by which every LMI holds
  // Start strictly inside: P_k = I/2, t below the smallest eigenvalue of every block there.
  VectorXd y = VectorXd::Zero(p.lmi.variables);
  for (int k = 0; k < p.nP; ++k)
    for (int a = 0; a < n; ++a) y[k * p.nn + sym_index(a, a)] = 0.5;
  double lmin = 0.5;
  for (std::size_t b = 0; b < p.lmi.blocks.size(); ++b)
    if (static_cast<int>(b) < p.first_p_block) lmin = std::min(lmin, lambda_min(p.lmi.blocks[b].evaluate(y)));
  y[p.t_var] = lmin - 1.0;
  p.lmi.start = y;
  return p;
}

std::vector<MatrixXd> lyapunov_matrices(const Program& p, const VectorXd& y) {
  std::vector<MatrixXd> P;
  for (int k = 0; k < p.nP; ++k) {
    MatrixXd M(p.n, p.n);
    for (int a = 0; a < p.n; ++a)
      for (int b = 0; b <= a; ++b) M(a, b) = M(b, a) = y[k * p.nn + sym_index(a, b)];
    P.push_back(M);
  }
  return P;
}

struct Outcome {
  bool verified = false;
  double min_normalised = kNaN;  ///< min over LMI matrices (without t) of lambda_min / max(1, ||.||)
  double min_p = kNaN;           ///< min lambda_min(P_k)
  std::vector<MatrixXd> P;       ///< scaled coordinates
  LmiSolution sol;
};

/// Solves at one alpha and checks the returned point in double precision, whatever DSDP says.
Outcome solve_and_verify(Condition cond, const std::vector<std::vector<MatrixXd>>& G, double alpha,
                         const CertifySettings& s, int* blocks, int* variables) {
  const Program p = build_program(cond, G, alpha);
  *blocks = static_cast<int>(p.lmi.blocks.size());
  *variables = p.lmi.variables;
  Outcome o;
  o.sol = solve_lmi_program(p.lmi, s.sdp);
  if (!o.sol.y.allFinite()) return o;
  VectorXd y0 = o.sol.y;
  y0[p.t_var] = 0.0;  // the LMIs themselves, without the margin variable
  o.min_normalised = std::numeric_limits<double>::infinity();
  for (int b = 0; b < p.first_p_block; ++b) {
    const MatrixXd M = p.lmi.blocks[static_cast<std::size_t>(b)].evaluate(y0);
    const double scale = std::max(1.0, M.cwiseAbs().rowwise().sum().maxCoeff());  // >= ||M||_2
    o.min_normalised = std::min(o.min_normalised, lambda_min(M) / scale);
  }
  o.P = lyapunov_matrices(p, o.sol.y);
  o.min_p = std::numeric_limits<double>::infinity();
  for (const auto& P : o.P) o.min_p = std::min(o.min_p, lambda_min(P));
  o.verified = o.min_normalised >= s.margin && o.min_p >= s.margin;
  return o;
}

std::vector<MatrixXd> unscale(const std::vector<MatrixXd>& Pz, const VectorXd& d) {
  // V = z' P_z z with z = D^-1 x, so P_x = D^-1 P_z D^-1.
  std::vector<MatrixXd> out;
  const VectorXd dinv = d.cwiseInverse();
  for (const auto& P : Pz) out.push_back(dinv.asDiagonal() * P * dinv.asDiagonal());
  return out;
}

double max_cond(const std::vector<MatrixXd>& P) {
  double c = 0;
  for (const auto& M : P) c = std::max(c, cond_spd(M));
  return c;
}

/// max over mu(k) on the simplex grid, mu(k+1) at the vertices, of sqrt(V(k+1) / V(k)) maximised
/// over x: sqrt(lambda_max(L^-1 G' P(mu+) G L^-T)), P(mu) = L L'. Original coordinates.
double sampled_contraction(const BlendedLoop& loop, const std::vector<MatrixXd>& P, int grid) {
  const int r = loop.regions();
  double worst = 0;
  for_each_simplex_point(r, grid, [&](const VectorXd& mu) {
    if (std::isinf(worst)) return;
    const MatrixXd Gm = loop.blend(mu);
    MatrixXd Pm = MatrixXd::Zero(loop.states(), loop.states());
    for (std::size_t k = 0; k < P.size(); ++k) Pm += (P.size() > 1 ? mu[static_cast<Eigen::Index>(k)] : 1.0) * P[k];
    const Eigen::LLT<MatrixXd> llt(Pm);
    if (llt.info() != Eigen::Success) {
      worst = std::numeric_limits<double>::infinity();
      return;
    }
    const MatrixXd Linv = llt.matrixL().solve(MatrixXd::Identity(loop.states(), loop.states()));
    for (const auto& Pn : P) {
      const MatrixXd S = Linv * Gm.transpose() * Pn * Gm * Linv.transpose();
      const double e = Eigen::SelfAdjointEigenSolver<MatrixXd>(0.5 * (S + S.transpose()), Eigen::EigenvaluesOnly)
                           .eigenvalues()
                           .maxCoeff();
      worst = std::max(worst, std::sqrt(std::max(0.0, e)));
    }
  });
  return worst;
}

Counterexample search_counterexample(const BlendedLoop& loop, const CertifySettings& s) {
  Counterexample ce;
  // Constant memberships on a fine grid: growth rate rho(G(mu)).
  const int r = loop.regions();
  const MembershipGrid fine = membership_grid(loop.premises, r, s.frozen_grid, s.max_grid_points);
  ce.frozen_points = fine.per_premise;
  for (std::size_t k = 0; k < fine.mu.size(); ++k) {
    ++ce.sequences;
    const double rate = spectral_radius(loop.blend(fine.mu[k]));
    if (rate > ce.best_rate) {
      ce.best_rate = rate;
      ce.period = {fine.mu[k]};
      ce.premise_weights = {fine.weights[k]};
    }
  }
  // Periodic sequences over a coarse grid: rho(G(mu_L-1) ... G(mu_0))^(1/L), depth first; the
  // grid, then the period, shortened to at most max_sequences sequences.
  int points = s.periodic_grid, length = s.periodic_length;
  auto count = [&](int g) {
    const long n = loop.premises > 0 ? product_points(loop.premises, g, s.max_sequences)
                                     : simplex_points(r, std::max(1, g - 1), s.max_sequences);
    return periodic_sequences(n, length, s.max_sequences);
  };
  while (points > 2 && count(points) > s.max_sequences) --points;
  while (length > 1 && count(points) > s.max_sequences) --length;
  const MembershipGrid coarse = membership_grid(loop.premises, r, points, s.max_sequences);
  ce.periodic_points = coarse.per_premise;
  std::vector<MatrixXd> Gc;
  for (const auto& mu : coarse.mu) Gc.push_back(loop.blend(mu));
  std::vector<int> seq;
  std::function<void(const MatrixXd&)> rec = [&](const MatrixXd& prod) {
    const int L = static_cast<int>(seq.size());
    if (L >= 2) {
      ++ce.sequences;
      const double rate = std::pow(spectral_radius(prod), 1.0 / L);
      if (rate > ce.best_rate * (1 + 1e-12)) {
        ce.best_rate = rate;
        ce.period.clear();
        ce.premise_weights.clear();
        for (int q : seq) {
          ce.period.push_back(coarse.mu[static_cast<std::size_t>(q)]);
          ce.premise_weights.push_back(coarse.weights[static_cast<std::size_t>(q)]);
        }
      }
    }
    if (L == length) return;
    for (int q = 0; q < static_cast<int>(Gc.size()); ++q) {
      seq.push_back(q);
      rec(Gc[static_cast<std::size_t>(q)] * prod);
      seq.pop_back();
    }
  };
  rec(MatrixXd::Identity(loop.states(), loop.states()));
  ce.longest = std::max(1, length);
  // A growth rate within round-off of 1 is no counterexample.
  ce.found = ce.best_rate > 1.0 + 1e-9;
  if (ce.found) ce.growth_rate = ce.best_rate;
  return ce;
}

/// Periodic sequences on a grid of the product memberships with n[i] points for premise i,
/// moving at most one cell per premise per sample (the closing step too); each cycle is counted
/// once (it starts at its smallest grid index). The period is shortened until the sequences
/// examined (at most cells * 3^(p (L-1)) per length L) stay within max_sequences.
Counterexample rate_limited_search(const BlendedLoop& loop, const std::vector<int>& n, int length, long max_sequences) {
  Counterexample ce;
  const int p = static_cast<int>(n.size());
  std::vector<MatrixXd> G;
  std::vector<std::vector<int>> cell;
  std::vector<VectorXd> weights;
  std::vector<int> idx(static_cast<std::size_t>(p), 0);
  for (;;) {
    VectorXd w(p);
    for (int i = 0; i < p; ++i)
      w[i] = static_cast<double>(idx[static_cast<std::size_t>(i)]) / (n[static_cast<std::size_t>(i)] - 1);
    G.push_back(loop.blend(product_memberships(w)));
    cell.push_back(idx);
    weights.push_back(w);
    int i = p - 1;
    while (i >= 0 && ++idx[static_cast<std::size_t>(i)] == n[static_cast<std::size_t>(i)]) idx[static_cast<std::size_t>(i--)] = 0;
    if (i < 0) break;
  }
  const long cells = static_cast<long>(G.size()), fan = product_points(p, 3, max_sequences);
  auto bound = [&](int L) {  // cells * (1 + fan + ... + fan^(L-1)), saturating
    long total = 0, power = cells;
    for (int l = 1; l <= L; ++l) {
      total += power;
      if (total > max_sequences) return max_sequences + 1;
      if (l < L && power > max_sequences / fan) return max_sequences + 1;
      power *= fan;
    }
    return total;
  };
  while (length > 1 && bound(length) > max_sequences) --length;
  auto near = [&](int u, int v) {
    for (int i = 0; i < p; ++i)
      if (std::abs(cell[static_cast<std::size_t>(u)][static_cast<std::size_t>(i)] -
                   cell[static_cast<std::size_t>(v)][static_cast<std::size_t>(i)]) > 1)
        return false;
    return true;
  };
  std::vector<int> seq;
  std::function<void(const MatrixXd&)> rec = [&](const MatrixXd& prod) {
    const int L = static_cast<int>(seq.size());
    if (L >= 1 && near(seq.front(), seq.back())) {
      ++ce.sequences;
      const double rate = std::pow(spectral_radius(prod), 1.0 / L);
      if (rate > ce.best_rate * (1 + 1e-12)) {
        ce.best_rate = rate;
        ce.period.clear();
        ce.premise_weights.clear();
        for (int q : seq) {
          ce.period.push_back(product_memberships(weights[static_cast<std::size_t>(q)]));
          ce.premise_weights.push_back(weights[static_cast<std::size_t>(q)]);
        }
      }
    }
    if (L == length) return;
    for (int k = 0; k < static_cast<int>(G.size()); ++k) {
      if (L > 0 && (k < seq.front() || !near(k, seq.back()))) continue;
      seq.push_back(k);
      rec(G[static_cast<std::size_t>(k)] * prod);
      seq.pop_back();
    }
  };
  rec(MatrixXd::Identity(loop.states(), loop.states()));
  ce.longest = length;
  ce.found = ce.best_rate > 1.0 + 1e-9;
  if (ce.found) ce.growth_rate = ce.best_rate;
  return ce;
}

const char* reference_of(Condition c) {
  switch (c) {
    case Condition::QuadraticPairs: return "common P, every G_ij";
    case Condition::QuadraticTanakaWang: return "Tanaka, Ikeda & Wang 1998";
    case Condition::QuadraticTuan: return "Tuan, Apkarian, Narikiyo & Yamamoto 2001";
    case Condition::MembershipDependent: return "Daafouz & Bernussou 2001, Guerra & Vermeiren 2004; Tuan et al. 2001";
  }
  return "";
}

}  // namespace

// ---------------------------------------------------------------------------------------------

MatrixXd BlendedLoop::G(int i, int j) const {
  return A[static_cast<std::size_t>(i)] - B[static_cast<std::size_t>(i)] * K[static_cast<std::size_t>(j)];
}

MatrixXd BlendedLoop::blend(const VectorXd& mu) const {
  MatrixXd S = MatrixXd::Zero(states(), states());
  for (int i = 0; i < regions(); ++i)
    for (int j = 0; j < regions(); ++j)
      if (mu[i] * mu[j] != 0.0) S += mu[i] * mu[j] * G(i, j);
  return S;
}

void validate(const BlendedLoop& loop) {
  const int r = loop.regions();
  if (r < 1) throw TuningError("blended loop: no regions");
  if (static_cast<int>(loop.B.size()) != r || static_cast<int>(loop.K.size()) != r)
    throw TuningError("blended loop: A, B and K must have one matrix per region");
  if (loop.premises < 0 || loop.premises > 30 || (loop.premises > 0 && r != (1 << loop.premises)))
    throw TuningError("blended loop: " + std::to_string(loop.premises) + " premises need 2^" +
                      std::to_string(loop.premises) + " regions, not " + std::to_string(r));
  const int n = loop.states();
  if (n < 1) throw TuningError("blended loop: empty state");
  for (int i = 0; i < r; ++i) {
    const auto& A = loop.A[static_cast<std::size_t>(i)];
    const auto& B = loop.B[static_cast<std::size_t>(i)];
    const auto& K = loop.K[static_cast<std::size_t>(i)];
    const std::string w = "blended loop, region " + std::to_string(i + 1) + ": ";
    if (A.rows() != n || A.cols() != n) throw TuningError(w + "A is not " + std::to_string(n) + "x" + std::to_string(n));
    if (B.rows() != n || B.cols() < 1) throw TuningError(w + "B must have " + std::to_string(n) + " rows");
    if (K.rows() != B.cols() || K.cols() != n) throw TuningError(w + "K must be n_in x n");
    if (B.cols() != loop.B[0].cols()) throw TuningError(w + "every B must have the same number of inputs");
    if (!A.allFinite() || !B.allFinite() || !K.allFinite()) throw TuningError(w + "non-finite entries");
  }
}

BlendedLoop blended_loop(const control::SystemConfig& cfg, const control::TuningSet& tuning) {
  BlendedLoop loop;
  // The memberships of a model by sector nonlinearity are the product set of its premises.
  loop.premises = cfg.model->np();
  for (const auto& z : cfg.model->premises()) loop.premise_names.push_back(z.name);
  const int nv = cfg.model->nv();
  if (static_cast<int>(tuning.regions.size()) != nv)
    throw TuningError("tuning: " + std::to_string(tuning.regions.size()) + " regions for model '" + cfg.model->name() +
                      "' of " + std::to_string(nv) + " vertices");
  for (int j = 0; j < nv; ++j) {
    const control::RegionTuning& t = tuning.regions[static_cast<std::size_t>(j)];
    const std::string w = "tuning region " + std::to_string(j + 1) + ": ";
    if (t.region != j + 1) throw TuningError(w + "has region number " + std::to_string(t.region));
    try {
      const control::LocalMpcProblem prob = control::make_local_problem(cfg, t);
      const control::AugmentedModel a = control::augment(prob.model);
      const control::PredictionMatrices p = control::prediction_matrices(a, t.np, t.nc);
      // The QP weighs the outputs by output_weight: its unconstrained gain is that of lambda / q.
      const auto g = control::unconstrained_gains(a, p, t.lambda / cfg.output_weight);
      loop.A.push_back(a.A);
      loop.B.push_back(a.B);
      loop.K.push_back(g.K_mpc);
    } catch (const TuningError&) {
      throw;
    } catch (const std::exception& e) {
      throw TuningError(w + e.what());
    }
  }
  validate(loop);
  return loop;
}

const char* to_string(Condition c) {
  switch (c) {
    case Condition::QuadraticPairs: return "quadratic, all pairs";
    case Condition::QuadraticTanakaWang: return "quadratic, Tanaka-Wang relaxation";
    case Condition::QuadraticTuan: return "quadratic, Tuan relaxation";
    case Condition::MembershipDependent: return "membership-dependent (poly-quadratic)";
  }
  return "unknown";
}

const char* key_of(Condition c) {
  switch (c) {
    case Condition::QuadraticPairs: return "quadratic_pairs";
    case Condition::QuadraticTanakaWang: return "quadratic_tanaka_wang";
    case Condition::QuadraticTuan: return "quadratic_tuan";
    case Condition::MembershipDependent: return "membership_dependent";
  }
  return "unknown";
}

void validate(const CertifySettings& s) {
  if (!(s.alpha_tolerance > 0 && s.alpha_tolerance < 1)) throw TuningError("certify: alpha_tolerance must be in (0, 1)");
  if (!(s.margin > 0 && s.margin < 1e-2)) throw TuningError("certify: margin must be in (0, 1e-2)");
  if (s.simplex_grid < 1) throw TuningError("certify: simplex_grid must be >= 1");
  if (s.frozen_grid < 2) throw TuningError("certify: frozen_grid must be >= 2");
  if (s.periodic_grid < 2) throw TuningError("certify: periodic_grid must be >= 2");
  if (s.periodic_length < 1 || s.periodic_length > 8) throw TuningError("certify: periodic_length must be in [1, 8]");
  if (s.conditions.empty()) throw TuningError("certify: no condition to try");
  for (double w : s.max_weight_step)
    if (!(w > 0 && w <= 1)) throw TuningError("certify: max_weight_step: every step must be in (0, 1]");
  if (s.max_grid_points < 1) throw TuningError("certify: max_grid_points must be >= 1");
  if (s.max_sequences < 1) throw TuningError("certify: max_sequences must be >= 1");
  if (s.rate_limited_length < 1 || s.rate_limited_length > 8)
    throw TuningError("certify: rate_limited_length must be in [1, 8]");
  for (std::size_t i = 0; i < s.conditions.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (s.conditions[i] == s.conditions[j]) throw TuningError("certify: a condition is listed twice");
}

VectorXd balancing_scaling(const BlendedLoop& loop) {
  const int n = loop.states();
  MatrixXd M = MatrixXd::Zero(n, n);
  for (int i = 0; i < loop.regions(); ++i)
    for (int j = 0; j < loop.regions(); ++j) M += loop.G(i, j).cwiseAbs();
  VectorXd d = VectorXd::Ones(n);
  // Parlett & Reinsch (1969): scale state k by a power of 2 until its off-diagonal row and column
  // sums are within a factor 2 (exact in floating point, so D costs no round-off).
  for (int sweep = 0; sweep < 100; ++sweep) {
    bool changed = false;
    for (int k = 0; k < n; ++k) {
      double c = 0, r = 0;
      for (int q = 0; q < n; ++q)
        if (q != k) {
          c += M(q, k);
          r += M(k, q);
        }
      if (c == 0 || r == 0) continue;
      const double s0 = c + r;
      double f = 1, cf2 = c;  // cf2 = c f^2: the column sum after scaling, times f
      while (cf2 < r / 2) {
        f *= 2;
        cf2 *= 4;
      }
      while (cf2 >= r * 2) {
        f /= 2;
        cf2 /= 4;
      }
      if (!((cf2 + r) / f < 0.95 * s0)) f = 1;  // not worth it
      if (f != 1) {
        M.col(k) *= f;  // G_z = D^-1 G D: column k times d_k, row k over d_k
        M.row(k) /= f;
        d[k] *= f;
        changed = true;
      }
    }
    if (!changed) break;
  }
  return d;
}

namespace {

using ScaledPairs = std::vector<std::vector<MatrixXd>>;

// Necessary bounds, from the spectra alone: max rho of G_jj, of G_ij (where), of G(mu) on the
// simplex grid. Returns the Tanaka-Wang bound, max(rho(G_jj), rho((G_ij + G_ji)/2)).
double spectral_bounds(const BlendedLoop& loop, const CertifySettings& s, CertifyResult& res) {
  const int r = loop.regions();
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j) {
      const double rho = spectral_radius(loop.G(i, j));
      if (i == j) res.max_rho_local = std::max(res.max_rho_local, rho);
      if (rho > res.max_rho_pairs) {
        res.max_rho_pairs = rho;
        res.worst_pair_i = i;
        res.worst_pair_j = j;
      }
    }
  double rho_tw = res.max_rho_local;
  for (int i = 0; i < r; ++i)
    for (int j = i + 1; j < r; ++j) rho_tw = std::max(rho_tw, spectral_radius(0.5 * (loop.G(i, j) + loop.G(j, i))));
  res.simplex_grid = simplex_n(loop, s);
  for_each_simplex_point(r, res.simplex_grid, [&](const VectorXd& mu) {
    res.max_rho_frozen = std::max(res.max_rho_frozen, spectral_radius(loop.blend(mu)));
  });
  return rho_tw;
}

// The pairs in scaled coordinates, G_z = D^-1 G D.
ScaledPairs scaled_pairs(const BlendedLoop& loop, const VectorXd& d) {
  const int r = loop.regions();
  ScaledPairs Gz(static_cast<std::size_t>(r));
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j)
      Gz[static_cast<std::size_t>(i)].push_back(d.cwiseInverse().asDiagonal() * loop.G(i, j) * d.asDiagonal());
  return Gz;
}

// The numbers of one condition: the solve at a = 1 and its verification, the sampled check of a
// held certificate, then the bisection of the decay rate. No wording (condition_note).
ConditionResult check_condition(Condition c, double alpha_lower_bound, const BlendedLoop& loop, const ScaledPairs& Gz,
                                const VectorXd& scaling, const CertifySettings& s,
                                const std::function<void(const CertifyProgress&)>& progress,
                                Clock::time_point t0) {
  const auto tc = Clock::now();
  ConditionResult cr;
  cr.condition = c;
  cr.alpha_lower_bound = alpha_lower_bound;
  auto report = [&](double alpha, bool ok, double lo, double hi) {
    if (progress) progress({c, cr.solves, alpha, ok, lo, hi, seconds_since(t0)});
  };
  Outcome one = solve_and_verify(c, Gz, 1.0, s, &cr.blocks, &cr.variables);
  ++cr.solves;
  cr.iterations += one.sol.iterations;
  cr.stop_reason = one.sol.stop_reason;
  cr.solution_type = one.sol.solution_type;
  cr.relative_gap = one.sol.relative_gap;
  cr.margin_t = one.sol.dual_objective;
  cr.lmi_min_eigenvalue = std::min(one.min_normalised, one.min_p);
  cr.holds = one.verified;
  report(1.0, one.verified, std::min(cr.alpha_lower_bound, 1.0), 1.0);
  if (cr.holds) {
    cr.P = unscale(one.P, scaling);
    cr.cond_p = max_cond(cr.P);
    cr.sampled_contraction = sampled_contraction(loop, cr.P, simplex_n(loop, s));
    // The LMIs verified but their consequence does not: a defect, never a certificate.
    if (!(cr.sampled_contraction < 1.0)) cr.holds = false;
  }
  if (cr.holds) {
    double lo = cr.alpha_lower_bound, hi = 1.0;
    std::vector<MatrixXd> best = one.P;
    if (s.bisect) {
      while (hi - lo > s.alpha_tolerance) {
        const double mid = 0.5 * (lo + hi);
        int b = 0, v = 0;
        Outcome o = solve_and_verify(c, Gz, mid, s, &b, &v);
        ++cr.solves;
        cr.iterations += o.sol.iterations;
        if (o.verified) {
          hi = mid;
          best = o.P;
        } else {
          lo = mid;
        }
        report(mid, o.verified, lo, hi);
      }
    }
    cr.alpha = hi;
    cr.P_alpha = unscale(best, scaling);
    cr.cond_p_alpha = max_cond(cr.P_alpha);
  }
  cr.seconds = seconds_since(tc);
  return cr;
}

// Why a condition does not hold, from its numbers; empty when it holds.
std::string condition_note(const ConditionResult& cr) {
  if (cr.holds) return {};
  if (!cr.P.empty())  // the solve at a = 1 verified (its P is kept), the sampled check did not
    return fmt::format("LMIs verified but the sampled check failed (contraction {:.6g}): not accepted",
                       cr.sampled_contraction);
  if (cr.alpha_lower_bound >= 1.0)
    return fmt::format("cannot hold: a matrix it bounds has spectral radius {:.6f} >= 1", cr.alpha_lower_bound);
  return fmt::format("infeasible at decay rate 1 (margin t = {:.3g}, smallest normalised eigenvalue {:.3g}; DSDP: {})",
                     cr.margin_t, cr.lmi_min_eigenvalue, cr.stop_reason);
}

// The one-line verdict, from the numbers of the result.
std::string verdict_of(const CertifyResult& res, const CertifySettings& s) {
  if (!res.certified) {
    if (res.counterexample.found)
      return fmt::format("not certified: counterexample, the linear blended loop grows by a factor {:.6f} per sample "
                         "along a periodic membership sequence of length {}",
                         res.counterexample.growth_rate, res.counterexample.period.size());
    return "not certified (the conditions are only sufficient)";
  }
  const auto& h = res.conditions[static_cast<std::size_t>(res.held)];
  std::string v =
      s.bisect ? fmt::format("certified by {} ({}): V(k+1) <= a^2 V(k), decay rate a = {:.5f}, cond(P) = {:.3g}",
                             to_string(h.condition), reference_of(h.condition), h.alpha, h.cond_p)
               : fmt::format("certified by {} ({}): V(k+1) < V(k), cond(P) = {:.3g} (decay rate not bisected)",
                             to_string(h.condition), reference_of(h.condition), h.cond_p);
  const ConditionResult* best = &h;
  for (const auto& c : res.conditions)
    if (c.holds && c.alpha < best->alpha) best = &c;
  if (best != &h) v += fmt::format("; best decay rate {:.5f} ({})", best->alpha, to_string(best->condition));
  return v;
}

}  // namespace

CertifyResult certify(const BlendedLoop& loop, const CertifySettings& s,
                      const std::function<void(const CertifyProgress&)>& progress) {
  const auto t0 = Clock::now();
  validate(loop);
  validate(s);
  if (!s.max_weight_step.empty() && static_cast<int>(s.max_weight_step.size()) != loop.premises)
    throw TuningError("certify: max_weight_step has " + std::to_string(s.max_weight_step.size()) +
                      " steps; the loop's memberships are products of " + std::to_string(loop.premises) + " premises");
  const int r = loop.regions(), n = loop.states();
  CertifyResult res;
  for (int i = 0; i < loop.premises; ++i)
    res.premise_names.push_back(static_cast<std::size_t>(i) < loop.premise_names.size()
                                    ? loop.premise_names[static_cast<std::size_t>(i)]
                                    : "z" + std::to_string(i + 1));
  const double rho_tw = spectral_bounds(loop, s, res);
  res.scaling = s.scale_states ? balancing_scaling(loop) : VectorXd::Ones(n);
  const ScaledPairs Gz = scaled_pairs(loop, res.scaling);

  bool searched = false;
  if (s.counterexample_first) {
    res.counterexample = search_counterexample(loop, s);
    searched = true;
  }
  for (Condition c : s.conditions) {
    if (res.counterexample.found) break;  // no condition can hold along a growing sequence
    if (r == 1 && c != Condition::QuadraticPairs) continue;  // one region: the relaxations say nothing more
    // No a below the spectral radius of a matrix the condition bounds can satisfy it.
    const double lower = c == Condition::QuadraticPairs        ? res.max_rho_pairs
                         : c == Condition::QuadraticTanakaWang ? rho_tw
                                                               : res.max_rho_frozen;
    ConditionResult cr = check_condition(c, lower, loop, Gz, res.scaling, s, progress, t0);
    cr.note = condition_note(cr);
    res.conditions.push_back(cr);
    if (cr.holds) {
      if (res.held < 0) res.held = static_cast<int>(res.conditions.size()) - 1;
      res.alpha = std::isnan(res.alpha) ? cr.alpha : std::min(res.alpha, cr.alpha);
      if (s.stop_at_first) break;
    }
  }
  res.certified = res.held >= 0;
  if (!res.certified) {
    if (!searched) res.counterexample = search_counterexample(loop, s);
    if (!s.max_weight_step.empty()) {
      std::vector<int> n;
      for (double w : s.max_weight_step) n.push_back(static_cast<int>(std::ceil(1.0 / w - 1e-12)) + 1);
      res.rate_limited = rate_limited_search(loop, n, s.rate_limited_length, s.max_sequences);
      res.rate_limited_searched = true;
    }
  }
  res.verdict = verdict_of(res, s);
  res.seconds = seconds_since(t0);
  return res;
}

std::string certificate_text(const CertifyResult& r) {
  std::string o, names;
  for (const auto& z : r.premise_names) names += (names.empty() ? "" : ", ") + z;
  const auto weights = [](const VectorXd& w) {
    std::string t;
    for (Eigen::Index i = 0; i < w.size(); ++i) t += fmt::format("{}{:.3f}", i ? ", " : "", w[i]);
    return t;
  };
  const auto grid_of = [&](int g) {
    return r.premise_names.empty() ? fmt::format("the simplex grid of spacing 1/{}", g)
                                   : fmt::format("{} points per premise ({}^{})", g, g, r.premise_names.size());
  };
  o += "Stability certificate of the blended loop x+ = sum_i sum_j mu_i mu_j (A_i - B_i K_j) x\n";
  o += fmt::format("  spectral radius: local loops max_j rho(G_jj) = {:.6f}, pairs max_ij rho(G_ij) = {:.6f} (i={}, j={}),\n"
           "  constant blends max rho(G(mu)) on the simplex grid of spacing 1/{} = {:.6f}\n",
           r.max_rho_local, r.max_rho_pairs, r.worst_pair_i + 1, r.worst_pair_j + 1, r.simplex_grid, r.max_rho_frozen);
  o += "  state scaling x = D z, D = [";
  for (Eigen::Index k = 0; k < r.scaling.size(); ++k) o += fmt::format("{}{:g}", k ? " " : "", r.scaling[k]);
  o += "]\n";
  o += "  condition                                  holds  a lower bound  decay rate a  cond(P)     DSDP at a=1"
       "                 gap      solves  its   time\n";
  for (const auto& c : r.conditions) {
    o += fmt::format("  {:<42} {:<5}  {:.6f}       {:<12}  {:<10}  {:<26}  {:.1e}  {:6d}  {:4d}  {:.2f} s\n", to_string(c.condition),
             c.holds ? "yes" : "no", c.alpha_lower_bound, c.holds ? fmt::format("{:.5f}", c.alpha) : std::string("-"),
             c.holds ? fmt::format("{:.3g}", c.cond_p) : std::string("-"), c.stop_reason, c.relative_gap, c.solves,
             c.iterations, c.seconds);
    if (!c.note.empty()) o += "      " + c.note + "\n";
    if (c.holds)
      o += fmt::format("      verified: smallest normalised LMI eigenvalue {:.3g}; sampled contraction of sqrt(V) {:.6f}; "
               "cond(P) at the best a {:.3g}\n",
               c.lmi_min_eigenvalue, c.sampled_contraction, c.cond_p_alpha);
  }
  if (!r.certified) {
    const auto& ce = r.counterexample;
    if (ce.found) {
      o += fmt::format("  counterexample: growth factor {:.6f} per sample, period {}, repeated:\n", ce.growth_rate,
               static_cast<int>(ce.period.size()));
      for (std::size_t k = 0; k < ce.period.size(); ++k) {
        o += fmt::format("    mu({}) = [", static_cast<int>(k));
        for (Eigen::Index i = 0; i < ce.period[k].size(); ++i) o += fmt::format("{}{:.4f}", i ? " " : "", ce.period[k][i]);
        o += "]";
        if (ce.premise_weights[k].size() > 0) o += "  (lower-vertex weights of " + names + ": " + weights(ce.premise_weights[k]) + ")";
        o += "\n";
      }
      if (r.conditions.empty()) o += "  (the LMIs were not solved: no condition can hold along this sequence)\n";
    } else {
      o += fmt::format("  no growing membership sequence found ({} searched, largest growth factor {:.6f} per sample)\n",
               ce.sequences, ce.best_rate);
    o += fmt::format("  searched: constant memberships on {}, periodic sequences up to length {} on {}\n",
                     grid_of(ce.frozen_points), ce.longest, grid_of(ce.periodic_points));
    }
  }
  if (r.rate_limited_searched) {
    const auto& rl = r.rate_limited;
    o += fmt::format("  rate-limited search (lower-vertex weights of {} change by at most one grid cell per sample, "
             "periods <= {}, {} sequences): largest growth factor {:.6f} per sample{}\n",
             names, rl.longest, rl.sequences, rl.best_rate, rl.found ? " (grows)" : " (no growing sequence found)");
    for (std::size_t k = 0; k < rl.period.size(); ++k)
      o += fmt::format("    ({})({}) = ({})\n", names, static_cast<int>(k), weights(rl.premise_weights[k]));
  }
  o += fmt::format("verdict: {}\n", r.verdict);
  o += fmt::format("time: {:.2f} s\n", r.seconds);
  return o;
}

}  // namespace tsmpc::tuning
