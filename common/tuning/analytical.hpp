#pragma once
// The paper's analytical tuner (sec. III), one local model at a time, as fixed by
// ../shared/reference/tuning-and-metrics.md sec. 1 and documented in docs/tuning.md:
//   III-A  Nc from the effective rank of H = (Phi'Phi + Rbar)^-1 at large horizons Np0 > Nc0;
//   III-B  Np from the LMI of eq. (15)-(16) (solved by DSDP) and the element-based
//          identification of X_Np, with a documented spectral-radius fallback;
//   III-C  lambda = diag(lambda_factor * Phi'Phi) at the chosen (Nc, Np) (eq. 21-22).
// Every free choice is a field of AnalyticalSettings; every intermediate is kept in the result.
// One pass, no closed-loop simulation; deterministic (no clocks or threads in the numbers).
#include <Eigen/Dense>
#include <array>
#include <string>
#include <vector>

#include "control/config.hpp"
#include "control/prediction.hpp"
#include "tuning/erank.hpp"
#include "tuning/sdp.hpp"

namespace tsmpc::tuning {

struct AnalyticalSettings {
  // --- III-A: control horizon -------------------------------------------------------------
  int np0 = 40;          ///< Np0: the "large" prediction horizon H is built at (> nc0)
  int nc0 = 10;          ///< Nc0: the "large" control horizon H is built at (>= 1)
  double lambda0 = 1.0;  ///< the lambda on every move inside H = (Phi'Phi + lambda0 I)^-1 (scaled units)
  /// Input scaling for the Nc step: H is built for u_scaled = u / input_scale, one entry per
  /// input (empty: 1, the physical units). The lambda of III-C is invariant to it (see
  /// docs/tuning.md), the erank is not.
  Eigen::VectorXd input_scale;
  /// The dependence of erank (and Nc) on Nc0 and lambda0 is reported over this grid (at np0).
  std::vector<int> sensitivity_nc0{5, 10, 20};
  std::vector<double> sensitivity_lambda0{0.01, 1.0, 100.0};

  // --- III-B: prediction horizon ----------------------------------------------------------
  SdpSettings sdp;         ///< DSDP options for the LMI of eq. (16)
  double gamma_max = 1.0;  ///< the paper's bound 0 < gamma <= gamma_max for ||A - B K||_2 < gamma
  int np_min = 0;          ///< smallest candidate Np (0 = Nc + 1)
  int np_max = 60;         ///< largest candidate Np (and the range of the X_Np identification)
  /// Fallback rule: the smallest candidate Np whose rho(A - B K_mpc) <= min rho + rho_tolerance.
  double rho_tolerance = 1e-3;
  /// (A, B) is controllable when rank [B, AB, ..., A^(n-1) B] = n_A, counting singular values
  /// above controllability_tolerance * sigma_max.
  double controllability_tolerance = 1e-10;

  // --- III-C: weights -------------------------------------------------------------------
  double lambda_factor = 0.5;  ///< Rbar_opt = lambda_factor * Phi'Phi (eq. 21: 1/2)

  // --- execution ----------------------------------------------------------------------------
  /// The four regions are independent: threads to tune them on (0 = hardware concurrency,
  /// 1 = sequential, the default: on the loaded 2-core target threads only widened the tail).
  /// The numbers do not depend on it.
  int threads = 1;
};

/// Throws TuningError naming the setting (e.g. Np0 <= Nc0).
void validate(const AnalyticalSettings& s);

/// One point of the reported dependence of III-A on its free parameters.
struct NcSensitivity {
  int nc0 = 0;
  double lambda0 = 0.0;
  double erank = 0.0;
  int nc = 0;  ///< round(erank / n_in), clamped
};

/// III-A: what the control-horizon step found.
struct NcStep {
  int np0 = 0, nc0 = 0;
  double lambda0 = 0.0;
  EffectiveRank h0;            ///< sigma, p, entropy and erank of H at (Np0, Nc0)
  double cond_h0 = 0.0;        ///< cond(H) at (Np0, Nc0)
  double erank_per_input = 0.0;  ///< erank / n_in
  int nc_rounded = 0;          ///< round(erank / n_in) before clamping
  int nc = 0;                  ///< clamped to 1 <= Nc < Np0
  bool clamped = false;
  double cond_h = 0.0;         ///< cond(H) = sigma_max / sigma_min at (Np0, Nc)
  std::vector<NcSensitivity> sensitivity;
};

/// One candidate prediction horizon of III-B.
struct NpCandidate {
  int np = 0;
  double x_np = 0.0;  ///< X_Np = (Phi'Phi)(0,0) = sum_{i=0}^{Np-1} ((C A^i B)(:,0))^2
  double rho = 0.0;   ///< rho(A - B K_mpc(Np, Nc, lambda(Np))), lambda(Np) = diag(factor Phi'Phi)
};

/// III-B: what the prediction-horizon step found.
struct NpStep {
  NormLmiResult lmi;               ///< DSDP's gamma and K_opt (eq. 16)
  double gamma_closed_form = 0.0;  ///< ||(I - B B^+) A||_2, the same optimum in closed form
  bool norm_condition_holds = false;  ///< gamma <= gamma_max (eq. 15's sufficient condition)
  double rho_lmi_gain = 0.0;       ///< rho(A - B K_opt)
  // element-based identification
  double x_target = 0.0;           ///< (Phi'Phi)^opt(0,0) implied by K_opt (docs/tuning.md)
  bool x_target_valid = false;     ///< finite, > 0 and (I - M) invertible
  int matched_terms = 0;           ///< smallest n <= np_max with X_n >= x_target (0: none)
  bool identification_found = false;
  int np_identified = 0;           ///< max(matched_terms, smallest candidate)
  double rho_identified = 0.0;     ///< rho at np_identified
  // spectral-radius scan
  std::vector<NpCandidate> candidates;
  int np_rho_min = 0;
  double rho_min = 0.0;
  int np_fallback = 0;             ///< smallest Np with rho <= rho_min + rho_tolerance
  // decision
  int np = 0;
  std::string rule;    ///< "element-based identification" or "least-rho fallback"
  std::string reason;  ///< why that rule decided
};

/// III-C: the weights.
struct LambdaStep {
  Eigen::VectorXd phitphi_diag;  ///< diag(Phi'Phi) at (Nc, Np)
  Eigen::VectorXd lambda;        ///< lambda_factor * phitphi_diag, n_in Nc values
};

struct RegionResult {
  int region = 0;                      ///< 1..V
  Eigen::VectorXd premises;            ///< the vertex's premises z (np values)
  int controllability_rank = 0;        ///< of the augmented (A, B)
  NcStep nc;
  NpStep np;
  LambdaStep lambda;
  control::RegionTuning tuning;        ///< the chosen (Nc, Np, lambda)
  double rho = 0.0;                    ///< rho(A - B K_mpc) of the chosen triple
  Eigen::VectorXcd eigenvalues;        ///< of that closed loop
  /// Wall time of each step, ms (diagnostics only; not part of the deterministic numbers).
  double ms_nc = 0.0, ms_sdp = 0.0, ms_np = 0.0, ms_lambda = 0.0;
};

struct AnalyticalResult {
  AnalyticalSettings settings;
  std::vector<RegionResult> regions;  ///< one per vertex of the model, region order
  control::TuningSet tuning;  ///< method "analytical"
  double wall_time_s = 0.0;   ///< the whole tuner (reported, not part of the numbers)
};

/// Tunes one augmented local model (n_A x n_A, n_A x n_in, n_out x n_A). Throws TuningError for
/// bad settings, an uncontrollable model, a failed SDP, or no stabilising Np in the range.
RegionResult tune_local_model(const control::AugmentedModel& a, int region, const AnalyticalSettings& s);

/// All four vertex models of a configuration (the same ZOH models the controllers use).
AnalyticalResult tune_analytical(const control::SystemConfig& cfg, const AnalyticalSettings& s = {});

/// The augmented model of region 1..4, exactly as make_local_problem discretises it.
control::AugmentedModel region_model(const control::SystemConfig& cfg, int region);

/// max |eig(M)| (closed-loop and Lyapunov checks of the tuning and the certificate).
double spectral_radius(const Eigen::MatrixXd& M);

}  // namespace tsmpc::tuning
