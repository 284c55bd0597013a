#include "tuning/analytical.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <string>

namespace tsmpc::tuning {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string region_prefix(int region) { return "region " + std::to_string(region) + ": "; }

/// Block-diagonal input scaling over Nc moves: Phi_scaled = Phi * D.
VectorXd move_scale(const Eigen::Vector3d& s, int nu, int nc) {
  VectorXd d(nu * nc);
  for (int j = 0; j < nc; ++j)
    for (int i = 0; i < nu; ++i) d[j * nu + i] = s[i];
  return d;
}

/// H = (Phi_s'Phi_s + lambda0 I)^-1 with Phi_s = Phi diag(d).
MatrixXd hessian_inverse_scaled(const control::AugmentedModel& a, int np, int nc, double lambda0,
                                const Eigen::Vector3d& scale) {
  const auto p = control::prediction_matrices(a, np, nc);
  const VectorXd d = move_scale(scale, static_cast<int>(a.B.cols()), nc);
  const MatrixXd Phis = p.Phi * d.asDiagonal();
  MatrixXd G = Phis.transpose() * Phis;
  G.diagonal().array() += lambda0;
  return G.ldlt().solve(MatrixXd::Identity(G.rows(), G.cols()));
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

/// H is symmetric positive definite, so its singular values are its eigenvalues: the symmetric
/// eigensolver gives them several times faster than an SVD (tests check both agree).
VectorXd spd_singular_values(const MatrixXd& H) {
  VectorXd ev = Eigen::SelfAdjointEigenSolver<MatrixXd>(H, Eigen::EigenvaluesOnly).eigenvalues();
  return ev.reverse();  // descending
}

double cond(const MatrixXd& H) {
  const VectorXd sv = spd_singular_values(H);
  return sv(0) / sv(sv.size() - 1);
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

double spectral_radius(const MatrixXd& M) { return M.eigenvalues().cwiseAbs().maxCoeff(); }

}  // namespace

void validate(const AnalyticalSettings& s) {
  if (s.nc0 < 1) throw TuningError("analytical: Nc0 must be >= 1, got " + std::to_string(s.nc0));
  if (s.np0 <= s.nc0)
    throw TuningError("analytical: Np0 must be > Nc0 (the paper's Nc < Np), got Np0=" + std::to_string(s.np0) +
                      " Nc0=" + std::to_string(s.nc0));
  if (!(s.lambda0 > 0.0) || !std::isfinite(s.lambda0))
    throw TuningError("analytical: lambda0 (inside H) must be finite and > 0");
  for (int i = 0; i < 3; ++i)
    if (!(s.input_scale[i] > 0.0) || !std::isfinite(s.input_scale[i]))
      throw TuningError("analytical: input_scale entries must be finite and > 0");
  if (s.np_max < 2) throw TuningError("analytical: np_max must be >= 2");
  if (s.np_min < 0 || (s.np_min > 0 && s.np_min > s.np_max))
    throw TuningError("analytical: need 0 <= np_min <= np_max");
  if (!(s.rho_tolerance >= 0.0)) throw TuningError("analytical: rho_tolerance must be >= 0");
  if (!(s.gamma_max > 0.0)) throw TuningError("analytical: gamma_max must be > 0");
  if (!(s.lambda_factor > 0.0) || !std::isfinite(s.lambda_factor))
    throw TuningError("analytical: lambda_factor must be finite and > 0");
  if (!(s.controllability_tolerance > 0.0 && s.controllability_tolerance < 1.0))
    throw TuningError("analytical: controllability_tolerance must be in (0, 1)");
}

RegionResult tune_local_model(const control::AugmentedModel& a, int region, const AnalyticalSettings& s) {
  validate(s);
  const std::string pre = region_prefix(region);
  const int nA = static_cast<int>(a.A.rows());
  const int nu = static_cast<int>(a.B.cols());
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

  // ---------------- III-A: Nc from the effective rank of H --------------------------------
  NcStep& ncs = r.nc;
  ncs.np0 = s.np0;
  ncs.nc0 = s.nc0;
  ncs.lambda0 = s.lambda0;
  const MatrixXd H0 = hessian_inverse_scaled(a, s.np0, s.nc0, s.lambda0, s.input_scale);
  ncs.h0 = effective_rank_of_spectrum(spd_singular_values(H0));
  ncs.cond_h0 = ncs.h0.sigma(0) / ncs.h0.sigma(ncs.h0.sigma.size() - 1);
  ncs.erank_per_input = ncs.h0.erank / nu;
  ncs.nc = nc_from_erank(ncs.h0.erank, nu, s.np0 - 1, &ncs.clamped, &ncs.nc_rounded);
  ncs.cond_h = cond(hessian_inverse_scaled(a, s.np0, ncs.nc, s.lambda0, s.input_scale));
  for (int nc0 : s.sensitivity_nc0) {
    if (nc0 < 1 || nc0 >= s.np0) continue;
    for (double l0 : s.sensitivity_lambda0) {
      if (!(l0 > 0.0)) continue;
      NcSensitivity row;
      row.nc0 = nc0;
      row.lambda0 = l0;
      row.erank =
          effective_rank_of_spectrum(spd_singular_values(hessian_inverse_scaled(a, s.np0, nc0, l0, s.input_scale))).erank;
      row.nc = nc_from_erank(row.erank, nu, s.np0 - 1, nullptr, nullptr);
      ncs.sensitivity.push_back(row);
    }
  }
  const int nc = ncs.nc;
  r.ms_nc = ms_since(t_step);
  t_step = clock::now();

  // ---------------- III-B: Np --------------------------------------------------------------
  NpStep& nps = r.np;
  nps.lmi = solve_norm_lmi(a.A, a.B, s.sdp);
  nps.gamma_closed_form = norm_lmi_closed_form(a.A, a.B).gamma;
  nps.norm_condition_holds = nps.lmi.gamma <= s.gamma_max;
  nps.rho_lmi_gain = spectral_radius(a.A - a.B * nps.lmi.K);
  r.ms_sdp = ms_since(t_step);
  t_step = clock::now();

  // (Phi'Phi)^opt implied by K_opt (docs/tuning.md, "element-based identification"):
  // the move sequence of the feedback K_opt, dU = -Khat x, Khat = [K; K Acl; ...; K Acl^(Nc-1)],
  // equated with the unconstrained MPC's dU = -H Phi' F x; with the paper's (F F')^-1 read as the
  // pseudo-inverse, H Phi'Phi = M := Khat F^+ Phi, so (Phi'Phi)^opt = Rbar M (I - M)^-1, at
  // (Np0, Nc) with Rbar = lambda0 (physical units).
  {
    const auto p0 = control::prediction_matrices(a, s.np0, nc);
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

  const int np_lo = std::max(nc + 1, s.np_min);
  if (np_lo > s.np_max)
    throw TuningError(pre + "no candidate Np: Nc + 1 = " + std::to_string(nc + 1) + " exceeds np_max = " +
                      std::to_string(s.np_max));
  // X_n for n = 1..np_max (independent of Nc: the first column's Markov parameters).
  {
    double x = 0.0;
    MatrixXd Ai = MatrixXd::Identity(nA, nA);
    for (int n = 1; n <= s.np_max; ++n) {
      x += (a.C * Ai * a.B).col(0).squaredNorm();
      Ai = Ai * a.A;
      if (nps.x_target_valid && nps.matched_terms == 0 && x >= nps.x_target) nps.matched_terms = n;
    }
  }
  nps.rho_min = std::numeric_limits<double>::infinity();
  for (int np = np_lo; np <= s.np_max; ++np) {
    const auto p = control::prediction_matrices(a, np, nc);
    const VectorXd lam = s.lambda_factor * (p.Phi.transpose() * p.Phi).diagonal();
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
  } else {
    if (!(nps.rho_min < 1.0))
      throw TuningError(pre + "no candidate Np in [" + std::to_string(np_lo) + ", " + std::to_string(s.np_max) +
                        "] gives a Schur-stable unconstrained closed loop (least rho = " +
                        std::to_string(nps.rho_min) + ")");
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

  r.ms_np = ms_since(t_step);
  t_step = clock::now();
  // ---------------- III-C: lambda = diag(1/2 Phi'Phi) at (Nc, Np) --------------------------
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
  res.tuning.method = "analytical";
  for (int j = 0; j < control::kRegions; ++j) {
    res.regions[j] = tune_local_model(region_model(cfg, j + 1), j + 1, s);
    res.regions[j].premises = control::vertex_premises(cfg.premises, j);
    res.tuning.regions[j] = res.regions[j].tuning;
  }
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace tsmpc::tuning
