#pragma once
// The LMI of the paper's eq. (15)-(16), solved as a real semidefinite program with DSDP:
//
//   min gamma  over gamma in R, K in R^(n_in x n_A)
//   s.t.  [[-gamma I, A - B K], [(A - B K)', -gamma I]] < 0      (<=> ||A - B K||_2 < gamma)
//
// and its closed form, used as a test oracle: min_K ||A - B K||_2 = ||(I - B B^+) A||_2,
// attained at K = B^+ A (any K with B K = B B^+ A). Set-up code; not real-time.
#include <Eigen/Dense>
#include <stdexcept>
#include <string>
#include <vector>

namespace tsmpc::tuning {

/// A tuning step that cannot produce a result (bad settings, uncontrollable model, SDP failure).
class TuningError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Settings out of their range: the input is wrong (the tools exit 2), not the method.
class SettingsError : public TuningError {
 public:
  using TuningError::TuningError;
};

/// Options handed to DSDP (all documented in DSDP 5.8's user guide).
struct SdpSettings {
  double gap_tolerance = 1e-7;   ///< DSDPSetGapTolerance (1e-8 and below makes DSDP 5.8 stop on an indefinite Schur matrix)
  /// A run DSDP stopped for a numerical reason (small steps, indefinite Schur matrix) is still
  /// accepted when its relative duality gap |P - D| / (1 + |D|) is below this.
  double accept_gap = 1e-7;
  int max_iterations = 200;      ///< DSDPSetMaxIts
  /// gamma <= gamma_bound is imposed as a box on the decision variables (DSDP needs bounded y);
  /// it only has to be far above the optimum.
  double variable_bound = 1e6;
};

/// Result of the SDP, with DSDP's own verdict.
struct NormLmiResult {
  double gamma = 0.0;          ///< optimal gamma returned by DSDP (its dual variable y_1)
  Eigen::MatrixXd K;           ///< gain, n_in x n_A
  double achieved_norm = 0.0;  ///< ||A - B K||_2 at the returned K (<= gamma when the LMI holds)
  double lmi_max_eigenvalue = 0.0;  ///< max eigenvalue of the LMI block at (gamma, K); < 0 strictly holds
  double primal_objective = 0.0;    ///< DSDP's primal objective (PP); -> -gamma at the optimum
  double dual_objective = 0.0;      ///< DSDP's dual objective b'y = -gamma (DD)
  int iterations = 0;               ///< DSDP iterations
  double relative_gap = 0.0;        ///< |P - D| / (1 + |D|) at the returned point
  bool converged = false;           ///< DSDP's own reason was "converged" (else accepted on the gap)
  std::string stop_reason;          ///< DSDP termination reason, e.g. "converged"
  std::string solution_type;        ///< DSDP solution type, e.g. "primal-dual feasible"
};

/// Solves the LMI with DSDP. Throws TuningError when DSDP fails, does not converge, or reports
/// the problem infeasible or unbounded (the message carries DSDP's reason). Thread-safe: DSDP is
/// not reentrant, so concurrent calls are serialised on an internal mutex.
NormLmiResult solve_norm_lmi(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const SdpSettings& s = {});

/// The block matrix of eq. (16) at (gamma, K).
Eigen::MatrixXd norm_lmi_block(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& K,
                               double gamma);

/// Closed form of the same optimum: gamma* = ||(I - B B^+) A||_2 and K* = B^+ A.
struct NormLmiClosedForm {
  double gamma = 0.0;
  Eigen::MatrixXd K;
};
NormLmiClosedForm norm_lmi_closed_form(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B);

/// Largest singular value.
double norm2(const Eigen::MatrixXd& M);

// ---------------------------------------------------------------------------------------------
// A general LMI program for DSDP (used by the stability certificate, tuning/certify.hpp):
//
//   max b'y  over y in R^m  s.t.  F_k(y) = F0_k + sum_i y_i F_ik >= 0 (PSD) for every block k,
//                                 |y_i| <= SdpSettings::variable_bound.
//
// Blocks are symmetric; only the lower triangle of each coefficient is read, zeros are dropped.

/// One symmetric block F0 + sum_i y_i F_i >= 0.
struct LmiBlock {
  int size = 0;                    ///< dimension of the block
  Eigen::MatrixXd constant;        ///< F0 (size x size); empty = zero
  struct Entry {
    int variable;  ///< 0-based index into y
    int row, col;  ///< lower triangle, row >= col
    double value;  ///< F_variable(row, col) (= F_variable(col, row))
  };
  std::vector<Entry> entries;      ///< the coefficient matrices, sparse
  /// Adds y_variable * M (M symmetric, size x size; exact zeros are not stored).
  void add(int variable, const Eigen::MatrixXd& M);
  /// F(y) as a dense matrix, for a posteriori checks.
  Eigen::MatrixXd evaluate(const Eigen::VectorXd& y) const;
};

struct LmiProgram {
  int variables = 0;            ///< m
  Eigen::VectorXd objective;    ///< b (m), maximised
  Eigen::VectorXd start;        ///< y0 (m): DSDP starts from it; strictly feasible is best
  std::vector<LmiBlock> blocks;
};

/// What DSDP returned. A returned point is never trusted by itself: the caller verifies it.
struct LmiSolution {
  bool usable = false;          ///< DSDP converged, or stopped with relative gap <= accept_gap
  Eigen::VectorXd y;            ///< DSDP's dual point (the LMI variables)
  double primal_objective = 0;  ///< DSDP's PP objective
  double dual_objective = 0;    ///< DSDP's DD objective (= b'y)
  double relative_gap = 0;      ///< |P - D| / (1 + |D|)
  int iterations = 0;           ///< DSDP iterations
  std::string stop_reason;      ///< e.g. "converged"
  std::string solution_type;    ///< e.g. "primal-dual feasible"
};

/// Solves with DSDP (serialised on the same mutex as solve_norm_lmi). Throws TuningError only
/// for malformed programs or DSDP API errors; a solve that does not converge is returned with
/// usable = false and DSDP's reason.
LmiSolution solve_lmi_program(const LmiProgram& p, const SdpSettings& s = {});

}  // namespace tsmpc::tuning
