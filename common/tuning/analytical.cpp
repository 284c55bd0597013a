#include "tuning/analytical.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <thread>
#include <vector>
#include <cmath>
#include <limits>
#include <string>

namespace tsmpc::tuning {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string region_prefix(int region) { return "region " + std::to_string(region) + ": "; }

/// Block-diagonal input scaling over Nc moves: Phi_scaled = Phi * D.
VectorXd move_scale(const VectorXd& s, int nu, int nc) {
  if (s.size() != 0 && s.size() != nu)
    throw TuningError("analytical: input_scale has " + std::to_string(s.size()) + " entries for " + std::to_string(nu) +
                      " inputs");
  VectorXd d(nu * nc);
  for (int j = 0; j < nc; ++j)
    for (int i = 0; i < nu; ++i) d[j * nu + i] = s.size() ? s[i] : 1.0;
  return d;
}

/// The Gram matrix G = Phi_s'Phi_s of the scaled prediction at (np, nc_max), Phi_s = Phi diag(d).
/// The Phi of a shorter control horizon nc is the leading n_in nc columns of Phi(np, nc_max), so
/// its Gram matrix is the leading block of G: one prediction serves every nc <= nc_max.
MatrixXd scaled_gram(const control::AugmentedModel& a, int np, int nc_max, const VectorXd& scale) {
  const auto p = control::prediction_matrices(a, np, nc_max);
  const VectorXd d = move_scale(scale, static_cast<int>(a.B.cols()), nc_max);
  const MatrixXd Phis = p.Phi * d.asDiagonal();
  return Phis.transpose() * Phis;
}

/// Singular values of H = (G_nc + lambda0 I)^-1, descending, G_nc the leading block of G.
/// H is symmetric positive definite: its singular values are its eigenvalues 1 / (mu_k + lambda0),
/// mu_k the eigenvalues of G_nc (tests check this against an SVD of H built independently).
VectorXd h_singular_values_from_gram_eigs(const VectorXd& mu_ascending, double lambda0) {
  VectorXd sv(mu_ascending.size());
  for (Eigen::Index k = 0; k < sv.size(); ++k) sv[k] = 1.0 / (std::max(mu_ascending[k], 0.0) + lambda0);
  return sv;  // mu ascending -> sigma descending
}

VectorXd gram_eigs(const MatrixXd& G, int nu, int nc) {
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(G.topLeftCorner(nu * nc, nu * nc), Eigen::EigenvaluesOnly).eigenvalues();
}

/// The leading np row blocks of a prediction at a longer horizon: F and Phi of horizon np.
control::PredictionMatrices leading(const control::PredictionMatrices& p, int ny, int np) {
  control::PredictionMatrices q;
  q.F = p.F.topRows(ny * np);
  q.Phi = p.Phi.topRows(ny * np);
  q.np = np;
  q.nc = p.nc;
  return q;
}

int nc_from_erank(double erank, int nu, int nc_max, bool* clamped, int* rounded) {
  const int r = static_cast<int>(std::lround(erank / nu));
  if (rounded) *rounded = r;
  int nc = r;
  if (nc < 1) nc = 1;
  if (nc > nc_max) nc = nc_max;
  if (clamped) *clamped = nc != r;
  return nc;
}

int controllability_rank(const control::AugmentedModel& a, double tol) {
  const Eigen::Index n = a.A.rows(), nu = a.B.cols();
  MatrixXd W(n, n * nu);
  MatrixXd blk = a.B;
  for (Eigen::Index i = 0; i < n; ++i) {
    W.middleCols(i * nu, nu) = blk;
    blk = a.A * blk;
  }
  const VectorXd sv = Eigen::JacobiSVD<MatrixXd>(W).singularValues();
  int rank = 0;
  for (Eigen::Index i = 0; i < sv.size(); ++i)
    if (sv[i] > tol * sv[0]) ++rank;
  return rank;
}

}  // namespace

double spectral_radius(const MatrixXd& M) { return M.eigenvalues().cwiseAbs().maxCoeff(); }

void validate(const AnalyticalSettings& s) {
  if (s.nc0 < 1) throw SettingsError("analytical: Nc0 must be >= 1, got " + std::to_string(s.nc0));
  if (s.np0 <= s.nc0)
    throw SettingsError("analytical: Np0 must be > Nc0 (the paper's Nc < Np), got Np0=" + std::to_string(s.np0) +
                      " Nc0=" + std::to_string(s.nc0));
  if (!(s.lambda0 > 0.0) || !std::isfinite(s.lambda0))
    throw SettingsError("analytical: lambda0 (inside H) must be finite and > 0");
  for (Eigen::Index i = 0; i < s.input_scale.size(); ++i)
    if (!(s.input_scale[i] > 0.0) || !std::isfinite(s.input_scale[i]))
      throw SettingsError("analytical: input_scale entries must be finite and > 0");
  if (s.np_max < 2) throw SettingsError("analytical: np_max must be >= 2, got " + std::to_string(s.np_max));
  if (s.np_min < 0 || (s.np_min > 0 && s.np_min > s.np_max))
    throw SettingsError("analytical: need 0 <= np_min <= np_max, got np_min " + std::to_string(s.np_min) + ", np_max " +
                      std::to_string(s.np_max));
  if (!(s.rho_tolerance >= 0.0)) throw SettingsError("analytical: rho_tolerance must be >= 0");
  if (!(s.gamma_max > 0.0)) throw SettingsError("analytical: gamma_max must be > 0");
  if (!(s.lambda_factor > 0.0) || !std::isfinite(s.lambda_factor))
    throw SettingsError("analytical: lambda_factor must be finite and > 0");
  if (s.threads < 0) throw SettingsError("analytical: threads must be >= 0");
  if (!(s.controllability_tolerance > 0.0 && s.controllability_tolerance < 1.0))
    throw SettingsError("analytical: controllability_tolerance must be in (0, 1)");
}

namespace {

// III-A: Nc from the effective rank of H = (Phi'Phi + lambda0 I)^-1 at (Np0, Nc0), with the
// dependence on the free parameters (Nc0, lambda0) when asked for.
NcStep nc_step(const control::AugmentedModel& a, const AnalyticalSettings& s) {
  const int nu = static_cast<int>(a.B.cols());
  NcStep ncs;
  ncs.np0 = s.np0;
  ncs.nc0 = s.nc0;
  ncs.lambda0 = s.lambda0;
  int nc_gram = s.nc0;
  for (int nc0 : s.sensitivity_nc0)
    if (nc0 >= 1 && nc0 < s.np0) nc_gram = std::max(nc_gram, nc0);
  const MatrixXd G = scaled_gram(a, s.np0, nc_gram, s.input_scale);
  const VectorXd mu0 = gram_eigs(G, nu, s.nc0);
  ncs.h0 = effective_rank_of_spectrum(h_singular_values_from_gram_eigs(mu0, s.lambda0));
  ncs.cond_h0 = ncs.h0.sigma(0) / ncs.h0.sigma(ncs.h0.sigma.size() - 1);
  ncs.erank_per_input = ncs.h0.erank / nu;
  ncs.nc = nc_from_erank(ncs.h0.erank, nu, s.np0 - 1, &ncs.clamped, &ncs.nc_rounded);
  if (ncs.nc <= nc_gram) {
    const VectorXd sv = h_singular_values_from_gram_eigs(gram_eigs(G, nu, ncs.nc), s.lambda0);
    ncs.cond_h = sv(0) / sv(sv.size() - 1);
  } else {  // Nc above every Nc0 considered (only when erank/n_in > Nc0)
    const MatrixXd Gc = scaled_gram(a, s.np0, ncs.nc, s.input_scale);
    const VectorXd sv = h_singular_values_from_gram_eigs(gram_eigs(Gc, nu, ncs.nc), s.lambda0);
    ncs.cond_h = sv(0) / sv(sv.size() - 1);
  }
  for (int nc0 : s.sensitivity_nc0) {
    if (nc0 < 1 || nc0 >= s.np0) continue;
    const VectorXd mu = nc0 == s.nc0 ? mu0 : gram_eigs(G, nu, nc0);
    for (double l0 : s.sensitivity_lambda0) {
      if (!(l0 > 0.0)) continue;
      NcSensitivity row;
      row.nc0 = nc0;
      row.lambda0 = l0;
      row.erank = effective_rank_of_spectrum(h_singular_values_from_gram_eigs(mu, l0)).erank;
      row.nc = nc_from_erank(row.erank, nu, s.np0 - 1, nullptr, nullptr);
      ncs.sensitivity.push_back(row);
    }
  }
  return ncs;
}

// (Phi'Phi)^opt implied by K_opt (docs/tuning.md, "element-based identification"):
// the move sequence of the feedback K_opt, dU = -Khat x, Khat = [K; K Acl; ...; K Acl^(Nc-1)],
// equated with the unconstrained MPC's dU = -H Phi' F x; with the paper's (F F')^-1 read as the
// pseudo-inverse, H Phi'Phi = M := Khat F^+ Phi, so (Phi'Phi)^opt = Rbar M (I - M)^-1, at
// (Np0, Nc) with Rbar = lambda0 (physical units). Sets x_target and x_target_valid.
void implied_x_target(const control::AugmentedModel& a, const AnalyticalSettings& s, int nc, NpStep& nps) {
  const int nA = static_cast<int>(a.A.rows());
  const int nu = static_cast<int>(a.B.cols());
  const auto p0 = control::prediction_matrices(a, s.np0, nc);  // Np0 > Nc0 >= ... checked: Nc < Np0
  const MatrixXd Acl = a.A - a.B * nps.lmi.K;
  MatrixXd Khat(nu * nc, nA);
  MatrixXd Kl = nps.lmi.K;
  for (int l = 0; l < nc; ++l) {
    Khat.middleRows(l * nu, nu) = Kl;
    Kl = Kl * Acl;
  }
  const MatrixXd Fpinv = Eigen::CompleteOrthogonalDecomposition<MatrixXd>(p0.F).pseudoInverse();
  const MatrixXd M = Khat * Fpinv * p0.Phi;
  const VectorXd d = move_scale(s.input_scale, nu, nc);
  const VectorXd lambda_phys = (s.lambda0 * d.array().square().inverse()).matrix();
  const MatrixXd ImM = MatrixXd::Identity(nu * nc, nu * nc) - M;
  const Eigen::FullPivLU<MatrixXd> lu(ImM);
  if (lu.isInvertible()) {
    const MatrixXd PtPopt = lambda_phys.asDiagonal() * M * lu.inverse();
    nps.x_target = PtPopt(0, 0);
    nps.x_target_valid = std::isfinite(nps.x_target) && nps.x_target > 0.0;
  } else {
    nps.x_target = std::numeric_limits<double>::quiet_NaN();
  }
}

// The first n with X_n >= x_target, X_n = sum_{i<n} ||(C A^i B)_{:,0}||^2 for n = 1..np_max
// (independent of Nc: the first column's Markov parameters); 0 when none.
int matched_terms(const control::AugmentedModel& a, int np_max, const NpStep& nps) {
  const int nA = static_cast<int>(a.A.rows());
  double x = 0.0;
  MatrixXd Ai = MatrixXd::Identity(nA, nA);
  for (int n = 1; n <= np_max; ++n) {
    x += (a.C * Ai * a.B).col(0).squaredNorm();
    Ai = Ai * a.A;
    if (nps.x_target_valid && x >= nps.x_target) return n;
  }
  return 0;
}

// Every Np in [np_lo, np_max] with lambda = lambda_factor diag(Phi'Phi): X_Np and rho; the least
// rho and the smallest Np within rho_tolerance of it.
void np_candidates(const control::AugmentedModel& a, const AnalyticalSettings& s, int nc, int np_lo, NpStep& nps) {
  nps.rho_min = std::numeric_limits<double>::infinity();
  // One prediction at np_max; the prediction of a shorter horizon is its leading row blocks.
  const int ny = static_cast<int>(a.C.rows());
  const auto pmax = control::prediction_matrices(a, s.np_max, nc);
  for (int np = np_lo; np <= s.np_max; ++np) {
    const auto p = leading(pmax, ny, np);
    const VectorXd lam = s.lambda_factor * p.Phi.colwise().squaredNorm().transpose();  // diag(Phi'Phi)
    const auto g = control::unconstrained_gains(a, p, lam);
    NpCandidate c;
    c.np = np;
    c.x_np = (p.Phi.col(0)).squaredNorm();
    c.rho = g.spectral_radius;
    nps.candidates.push_back(c);
    if (c.rho < nps.rho_min) {
      nps.rho_min = c.rho;
      nps.np_rho_min = np;
    }
  }
  for (const auto& c : nps.candidates)
    if (c.rho <= nps.rho_min + s.rho_tolerance) {
      nps.np_fallback = c.np;
      break;
    }
}

// Np by the element-based identification when it gives a Schur-stable loop, else the least-rho
// fallback; TuningError when no candidate is Schur stable.
void choose_np(const AnalyticalSettings& s, int np_lo, const std::string& pre, NpStep& nps) {
  auto rho_at = [&](int np) {
    for (const auto& c : nps.candidates)
      if (c.np == np) return c.rho;
    return std::numeric_limits<double>::quiet_NaN();
  };
  nps.identification_found = nps.matched_terms > 0;
  if (nps.identification_found) {
    nps.np_identified = std::max(nps.matched_terms, np_lo);
    nps.rho_identified = rho_at(nps.np_identified);
  }
  if (nps.identification_found && nps.rho_identified < 1.0) {
    nps.np = nps.np_identified;
    nps.rule = "element-based identification";
    nps.reason = "X_Np reaches (Phi'Phi)^opt(0,0) after " + std::to_string(nps.matched_terms) +
                 " terms and the closed loop at that Np is Schur stable";
    return;
  }
  if (!(nps.rho_min < 1.0))
    throw TuningError(pre + "no candidate Np in [" + std::to_string(np_lo) + ", " + std::to_string(s.np_max) +
                      "] gives a Schur-stable unconstrained closed loop (least rho = " + std::to_string(nps.rho_min) +
                      ")");
  nps.np = nps.np_fallback;
  nps.rule = "least-rho fallback";
  if (!nps.x_target_valid)
    nps.reason = "the element-based identification has no solution: (Phi'Phi)^opt(0,0) implied by K_opt is " +
                 std::string(std::isfinite(nps.x_target) ? "not positive" : "undefined (I - M singular)");
  else if (!nps.identification_found)
    nps.reason = "the element-based identification has no solution: X_Np stays below (Phi'Phi)^opt(0,0) up to np_max";
  else
    nps.reason = "the identified Np = " + std::to_string(nps.np_identified) + " is not Schur stable (rho = " +
                 std::to_string(nps.rho_identified) + ")";
  nps.reason += "; smallest Np with rho <= min rho + " + std::to_string(s.rho_tolerance);
}

}  // namespace

RegionResult tune_local_model(const control::AugmentedModel& a, int region, const AnalyticalSettings& s) {
  validate(s);
  const std::string pre = region_prefix(region);
  const int nA = static_cast<int>(a.A.rows());
  if (a.A.cols() != nA || a.B.rows() != nA || a.C.cols() != nA)
    throw TuningError(pre + "inconsistent augmented model dimensions");
  if (!a.A.allFinite() || !a.B.allFinite() || !a.C.allFinite())
    throw TuningError(pre + "augmented model has non-finite entries");

  RegionResult r;
  r.region = region;
  using clock = std::chrono::steady_clock;
  auto ms_since = [](clock::time_point t) { return std::chrono::duration<double, std::milli>(clock::now() - t).count(); };
  auto t_step = clock::now();
  r.controllability_rank = controllability_rank(a, s.controllability_tolerance);
  if (r.controllability_rank < nA)
    throw TuningError(pre + "the augmented model (A, B) is not controllable: rank of [B AB ... A^" +
                      std::to_string(nA - 1) + "B] is " + std::to_string(r.controllability_rank) + " < n_A = " +
                      std::to_string(nA));

  r.nc = nc_step(a, s);  // III-A
  const int nc = r.nc.nc;
  r.ms_nc = ms_since(t_step);
  t_step = clock::now();

  // III-B: Np from the LMI (15)-(16), the element-based identification and the spectral radius.
  NpStep& nps = r.np;
  nps.lmi = solve_norm_lmi(a.A, a.B, s.sdp);
  nps.gamma_closed_form = norm_lmi_closed_form(a.A, a.B).gamma;
  nps.norm_condition_holds = nps.lmi.gamma <= s.gamma_max;
  nps.rho_lmi_gain = spectral_radius(a.A - a.B * nps.lmi.K);
  r.ms_sdp = ms_since(t_step);
  t_step = clock::now();
  implied_x_target(a, s, nc, nps);
  const int np_lo = std::max(nc + 1, s.np_min);
  if (np_lo > s.np_max)
    throw TuningError(pre + "no candidate Np: Nc + 1 = " + std::to_string(nc + 1) + " exceeds np_max = " +
                      std::to_string(s.np_max));
  nps.matched_terms = matched_terms(a, s.np_max, nps);
  np_candidates(a, s, nc, np_lo, nps);
  choose_np(s, np_lo, pre, nps);
  r.ms_np = ms_since(t_step);
  t_step = clock::now();

  // III-C: lambda = diag(1/2 Phi'Phi) at (Nc, Np).
  const auto p = control::prediction_matrices(a, nps.np, nc);
  r.lambda.phitphi_diag = (p.Phi.transpose() * p.Phi).diagonal();
  r.lambda.lambda = s.lambda_factor * r.lambda.phitphi_diag;
  r.tuning.region = region;
  r.tuning.nc = nc;
  r.tuning.np = nps.np;
  r.tuning.lambda = r.lambda.lambda;
  const auto g = control::unconstrained_gains(a, p, r.lambda.lambda);
  r.rho = g.spectral_radius;
  r.eigenvalues = g.eigenvalues;
  r.ms_lambda = ms_since(t_step);
  return r;
}

control::AugmentedModel region_model(const control::SystemConfig& cfg, int region) {
  control::RegionTuning t;
  t.region = region;
  return control::augment(control::make_local_problem(cfg, t).model);
}

AnalyticalResult tune_analytical(const control::SystemConfig& cfg, const AnalyticalSettings& s) {
  const auto t0 = std::chrono::steady_clock::now();
  validate(s);
  AnalyticalResult res;
  res.settings = s;
  if (res.settings.input_scale.size() == 0) res.settings.input_scale = VectorXd::Ones(cfg.model->nu());  // as used
  res.tuning.method = "analytical";
  const int nv = cfg.model->nv();
  res.regions.resize(static_cast<std::size_t>(nv));
  res.tuning.regions.resize(static_cast<std::size_t>(nv));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(nv));
  auto one = [&](int j) {
    try {
      res.regions[j] = tune_local_model(region_model(cfg, j + 1), j + 1, s);
      res.regions[j].premises = control::vertex_premises(cfg, j + 1);
    } catch (...) {
      errors[j] = std::current_exception();
    }
  };
  int threads = s.threads > 0 ? s.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, nv);
  if (threads == 1) {
    for (int j = 0; j < nv; ++j) one(j);
  } else {
    std::atomic<int> next{0};
    auto work = [&]() {
      for (int j = next.fetch_add(1); j < nv; j = next.fetch_add(1)) one(j);
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
  }
  for (const auto& e : errors)  // the first failing region, in region order (deterministic)
    if (e) std::rethrow_exception(e);
  for (int j = 0; j < nv; ++j) res.tuning.regions[j] = res.regions[j].tuning;
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace tsmpc::tuning
