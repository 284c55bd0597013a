#include "tuning/sdp.hpp"

#include <dsdp5.h>

#include <cmath>
#include <memory>
#include <mutex>
#include <vector>

namespace tsmpc::tuning {
namespace {

// RAII owner of a DSDP solver; the cones created from it are owned by it (DSDPDestroy frees them).
struct DsdpDeleter {
  void operator()(DSDP_C* d) const noexcept {
    if (d) DSDPDestroy(d);
  }
};
using DsdpHandle = std::unique_ptr<DSDP_C, DsdpDeleter>;

void check(int info, const char* what) {
  if (info != 0) throw TuningError(std::string("SDP (DSDP) failed in ") + what + " (error code " + std::to_string(info) + ")");
}

const char* reason_text(DSDPTerminationReason r) {
  switch (r) {
    case DSDP_CONVERGED: return "converged";
    case DSDP_INFEASIBLE_START: return "infeasible start";
    case DSDP_SMALL_STEPS: return "small steps (numerical difficulties)";
    case DSDP_INDEFINITE_SCHUR_MATRIX: return "indefinite Schur matrix";
    case DSDP_MAX_IT: return "maximum iterations reached";
    case DSDP_NUMERICAL_ERROR: return "numerical error";
    case DSDP_UPPERBOUND: return "objective bound reached";
    case DSDP_USER_TERMINATION: return "user termination";
    case CONTINUE_ITERATING: return "not finished";
  }
  return "unknown";
}

const char* type_text(DSDPSolutionType t) {
  switch (t) {
    case DSDP_PDUNKNOWN: return "unknown";
    case DSDP_PDFEASIBLE: return "primal-dual feasible";
    case DSDP_UNBOUNDED: return "dual unbounded (primal infeasible)";
    case DSDP_INFEASIBLE: return "dual infeasible (primal unbounded)";
  }
  return "unknown";
}

// DSDP 5.8 keeps mutable global state (operation tables filled on first use, event counters):
// it is not reentrant, so every solve holds this lock. Everything else in the tuner runs freely.
std::mutex& dsdp_mutex() {
  static std::mutex m;
  return m;
}

// Packed lower-triangular index of (i, j), i >= j: DSDP's default symmetric storage.
int packed(int i, int j) { return i >= j ? i * (i + 1) / 2 + j : j * (j + 1) / 2 + i; }

}  // namespace

double norm2(const Eigen::MatrixXd& M) {
  if (M.size() == 0) return 0.0;
  return Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()(0);
}

Eigen::MatrixXd norm_lmi_block(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& K,
                               double gamma) {
  const Eigen::Index n = A.rows();
  Eigen::MatrixXd L(2 * n, 2 * n);
  const Eigen::MatrixXd Acl = A - B * K;
  L.topLeftCorner(n, n) = -gamma * Eigen::MatrixXd::Identity(n, n);
  L.bottomRightCorner(n, n) = -gamma * Eigen::MatrixXd::Identity(n, n);
  L.topRightCorner(n, n) = Acl;
  L.bottomLeftCorner(n, n) = Acl.transpose();
  return L;
}

NormLmiClosedForm norm_lmi_closed_form(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(B);
  NormLmiClosedForm c;
  c.K = cod.solve(A);  // B^+ A (minimum-norm least squares)
  c.gamma = norm2(A - B * c.K);
  return c;
}

namespace {

// One sparse matrix of DSDP's packed lower triangle. DSDP keeps pointers to the arrays: they
// must outlive DSDPSolve.
struct SparseMat {
  std::vector<int> idx;
  std::vector<double> val;
  void add(int packed_index, double v) {
    idx.push_back(packed_index);
    val.push_back(v);
  }
};

// The data of eq. (16) times -1 (solve_norm_lmi): C, then A_1 (gamma), then A_rc per K(r, c).
std::vector<SparseMat> norm_lmi_data(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  const int n = static_cast<int>(A.rows());
  const int nu = static_cast<int>(B.cols());
  std::vector<SparseMat> d(static_cast<std::size_t>(2 + nu * n));
  for (int c = 0; c < n; ++c)
    for (int r = 0; r < n; ++r)
      if (A(r, c) != 0.0) d[0].add(packed(n + c, r), A(r, c));  // lower-left block entry (n + c, r) = A(r, c)
  for (int i = 0; i < n; ++i) {
    d[1].add(packed(i, i), -1.0);
    d[1].add(packed(n + i, n + i), -1.0);
  }
  for (int r = 0; r < nu; ++r)
    for (int c = 0; c < n; ++c) {
      auto& v = d[static_cast<std::size_t>(2 + r * n + c)];
      for (int p = 0; p < n; ++p)
        if (B(p, r) != 0.0) v.add(packed(n + c, p), B(p, r));
    }
  return d;
}

// The settings both solves share; then DSDPSetup.
void setup(DSDP dsdp, const SdpSettings& s) {
  check(DSDPSetYBounds(dsdp, -s.variable_bound, s.variable_bound), "DSDPSetYBounds");
  check(DSDPSetGapTolerance(dsdp, s.gap_tolerance), "DSDPSetGapTolerance");
  check(DSDPSetMaxIts(dsdp, s.max_iterations), "DSDPSetMaxIts");
  check(DSDPSetStandardMonitor(dsdp, 0), "DSDPSetStandardMonitor");
  check(DSDPSetup(dsdp), "DSDPSetup");
}

// Iterations, objectives and the relative gap |P - D| / (1 + |D|) of a finished solve.
template <class Result>
void read_objectives(DSDP dsdp, Result& res) {
  DSDPGetIts(dsdp, &res.iterations);
  DSDPGetPPObjective(dsdp, &res.primal_objective);
  DSDPGetDDObjective(dsdp, &res.dual_objective);
  res.relative_gap = std::abs(res.primal_objective - res.dual_objective) / (1.0 + std::abs(res.dual_objective));
}

// gamma and K from y = [gamma, vec_rowmajor(K)], checked against the LMI in double precision.
void read_norm_lmi_point(DSDP dsdp, const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, NormLmiResult& res) {
  const int n = static_cast<int>(A.rows());
  const int nu = static_cast<int>(B.cols());
  const int m = 1 + nu * n;
  std::vector<double> y(static_cast<std::size_t>(m));
  check(DSDPGetY(dsdp, y.data(), m), "DSDPGetY");
  res.gamma = y[0];
  res.K.resize(nu, n);
  for (int r = 0; r < nu; ++r)
    for (int c = 0; c < n; ++c) res.K(r, c) = y[static_cast<std::size_t>(1 + r * n + c)];
  res.achieved_norm = norm2(A - B * res.K);
  res.lmi_max_eigenvalue =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(norm_lmi_block(A, B, res.K, res.gamma), Eigen::EigenvaluesOnly)
          .eigenvalues()
          .maxCoeff();
  if (!std::isfinite(res.gamma) || !res.K.allFinite()) throw TuningError("SDP (DSDP) returned non-finite values");
  if (!(res.lmi_max_eigenvalue < 0.0))
    throw TuningError("SDP (DSDP) returned a point that does not satisfy the LMI (max eigenvalue " +
                      std::to_string(res.lmi_max_eigenvalue) + ")");
}

}  // namespace

NormLmiResult solve_norm_lmi(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const SdpSettings& s) {
  const int n = static_cast<int>(A.rows());
  const int nu = static_cast<int>(B.cols());
  if (A.cols() != n || B.rows() != n || nu < 1)
    throw TuningError("SDP: A must be square and B must have as many rows as A");
  if (!A.allFinite() || !B.allFinite()) throw TuningError("SDP: A or B has non-finite entries");
  const int m = 1 + nu * n;  // y = [gamma, vec_rowmajor(K)]
  const int dim = 2 * n;

  // DSDP solves  max b'y  s.t.  C - sum_i y_i A_i >= 0 (PSD), y_i numbered 1..m, C is index 0.
  // The LMI of eq. (16) times -1:  M(gamma, K) = [[gamma I, A - B K], [(A - B K)', gamma I]] >= 0.
  //   C     = [[0, A], [A', 0]]
  //   A_1   = -I                                   (gamma)
  //   A_rc  = [[0, B e_r e_c'], [e_c e_r' B', 0]]  (K(r, c), because -K_rc A_rc adds -B e_r e_c' K_rc)
  // b = (-1, 0, ..., 0): maximise -gamma.
  const std::lock_guard<std::mutex> lock(dsdp_mutex());
  DSDP raw = nullptr;
  check(DSDPCreate(m, &raw), "DSDPCreate");
  DsdpHandle dsdp(raw);
  SDPCone cone = nullptr;
  check(DSDPCreateSDPCone(dsdp.get(), 1, &cone), "DSDPCreateSDPCone");
  check(SDPConeSetBlockSize(cone, 0, dim), "SDPConeSetBlockSize");
  check(SDPConeSetSparsity(cone, 0, m + 1), "SDPConeSetSparsity");
  std::vector<SparseMat> data = norm_lmi_data(A, B);
  for (int v = 0; v <= m; ++v) {
    auto& q = data[static_cast<std::size_t>(v)];
    if (q.idx.empty()) continue;
    check(SDPConeSetASparseVecMat(cone, 0, v, dim, 1.0, 0, q.idx.data(), q.val.data(), static_cast<int>(q.idx.size())),
          "SDPConeSetASparseVecMat");
  }
  check(DSDPSetDualObjective(dsdp.get(), 1, -1.0), "DSDPSetDualObjective");
  for (int v = 2; v <= m; ++v) check(DSDPSetDualObjective(dsdp.get(), v, 0.0), "DSDPSetDualObjective");
  // Start inside the cone: gamma0 = 1 + ||A||_2 with K = 0 makes M strictly positive definite.
  check(DSDPSetY0(dsdp.get(), 1, 1.0 + 1.01 * norm2(A)), "DSDPSetY0");
  setup(dsdp.get(), s);
  check(DSDPSolve(dsdp.get()), "DSDPSolve");

  DSDPTerminationReason reason = CONTINUE_ITERATING;
  DSDPSolutionType type = DSDP_PDUNKNOWN;
  check(DSDPStopReason(dsdp.get(), &reason), "DSDPStopReason");
  check(DSDPGetSolutionType(dsdp.get(), &type), "DSDPGetSolutionType");
  NormLmiResult res;
  res.stop_reason = reason_text(reason);
  res.solution_type = type_text(type);
  read_objectives(dsdp.get(), res);
  if (type == DSDP_UNBOUNDED || type == DSDP_INFEASIBLE)
    throw TuningError("SDP (DSDP) reports the LMI problem " + res.solution_type);
  // DSDP may stop with a numerical reason after it has already closed the gap (its last steps
  // near the optimum are ill-conditioned); such a solution is accepted when the gap is below
  // accept_gap. Anything else is a failure.
  res.converged = reason == DSDP_CONVERGED;
  if (!res.converged && !(res.relative_gap <= s.accept_gap))
    throw TuningError("SDP (DSDP) did not converge: " + res.stop_reason + " (solution type: " + res.solution_type +
                      ", relative gap " + std::to_string(res.relative_gap) + ")");
  read_norm_lmi_point(dsdp.get(), A, B, res);
  return res;
}

void LmiBlock::add(int variable, const Eigen::MatrixXd& M) {
  if (M.rows() != size || M.cols() != size)
    throw TuningError("LMI block: coefficient is " + std::to_string(M.rows()) + "x" + std::to_string(M.cols()) +
                      ", block is " + std::to_string(size));
  for (int c = 0; c < size; ++c)
    for (int r = c; r < size; ++r)
      if (M(r, c) != 0.0) entries.push_back({variable, r, c, M(r, c)});
}

Eigen::MatrixXd LmiBlock::evaluate(const Eigen::VectorXd& y) const {
  Eigen::MatrixXd F = constant.size() ? constant : Eigen::MatrixXd::Zero(size, size);
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(size, size);  // lower triangle of sum y_i F_i
  for (const auto& e : entries) D(e.row, e.col) += y[e.variable] * e.value;
  Eigen::MatrixXd S = D + D.transpose();
  S.diagonal() = D.diagonal();
  F += S;
  return 0.5 * (F + F.transpose());
}

namespace {

// DSDP: max b'y s.t. C - sum_i y_i A_i >= 0, so C = F0 and A_i = -F_i; variables 1..m, C is 0.
// Per block, the m + 1 sparse matrices; checks the program's blocks and entries.
std::vector<std::vector<SparseMat>> program_data(const LmiProgram& p) {
  const int m = p.variables;
  const int nb = static_cast<int>(p.blocks.size());
  std::vector<std::vector<SparseMat>> data(static_cast<std::size_t>(nb));
  for (int k = 0; k < nb; ++k) {
    const LmiBlock& b = p.blocks[static_cast<std::size_t>(k)];
    if (b.size < 1) throw TuningError("LMI program: block " + std::to_string(k) + " has size < 1");
    if (b.constant.size() && (b.constant.rows() != b.size || b.constant.cols() != b.size))
      throw TuningError("LMI program: constant of block " + std::to_string(k) + " has the wrong size");
    auto& d = data[static_cast<std::size_t>(k)];
    d.resize(static_cast<std::size_t>(m + 1));
    if (b.constant.size())
      for (int c = 0; c < b.size; ++c)
        for (int r = c; r < b.size; ++r)
          if (b.constant(r, c) != 0.0) d[0].add(packed(r, c), b.constant(r, c));
    for (const auto& e : b.entries) {
      if (e.variable < 0 || e.variable >= m || e.row < e.col || e.row >= b.size)
        throw TuningError("LMI program: bad entry in block " + std::to_string(k));
      d[static_cast<std::size_t>(e.variable + 1)].add(packed(e.row, e.col), -e.value);
    }
  }
  return data;
}

}  // namespace

LmiSolution solve_lmi_program(const LmiProgram& p, const SdpSettings& s) {
  const int m = p.variables;
  const int nb = static_cast<int>(p.blocks.size());
  if (m < 1 || nb < 1) throw TuningError("LMI program: no variables or no blocks");
  if (p.objective.size() != m || p.start.size() != m)
    throw TuningError("LMI program: objective and start must have one entry per variable");
  if (!p.objective.allFinite() || !p.start.allFinite()) throw TuningError("LMI program: non-finite objective or start");
  // Its sparse data must outlive DSDPSolve: build every array first, then hand out pointers.
  std::vector<std::vector<SparseMat>> data = program_data(p);

  const std::lock_guard<std::mutex> lock(dsdp_mutex());
  DSDP raw = nullptr;
  check(DSDPCreate(m, &raw), "DSDPCreate");
  DsdpHandle dsdp(raw);
  SDPCone cone = nullptr;
  check(DSDPCreateSDPCone(dsdp.get(), nb, &cone), "DSDPCreateSDPCone");
  for (int k = 0; k < nb; ++k) {
    const int n = p.blocks[static_cast<std::size_t>(k)].size;
    check(SDPConeSetBlockSize(cone, k, n), "SDPConeSetBlockSize");
    auto& d = data[static_cast<std::size_t>(k)];
    int nnzmats = 0;
    for (const auto& q : d) nnzmats += q.idx.empty() ? 0 : 1;
    check(SDPConeSetSparsity(cone, k, nnzmats), "SDPConeSetSparsity");
    for (int v = 0; v <= m; ++v) {
      auto& q = d[static_cast<std::size_t>(v)];
      if (q.idx.empty()) continue;
      check(SDPConeSetASparseVecMat(cone, k, v, n, 1.0, 0, q.idx.data(), q.val.data(), static_cast<int>(q.idx.size())),
            "SDPConeSetASparseVecMat");
    }
  }
  for (int v = 0; v < m; ++v) {
    check(DSDPSetDualObjective(dsdp.get(), v + 1, p.objective[v]), "DSDPSetDualObjective");
    check(DSDPSetY0(dsdp.get(), v + 1, p.start[v]), "DSDPSetY0");
  }
  setup(dsdp.get(), s);
  const int solve_info = DSDPSolve(dsdp.get());

  LmiSolution res;
  DSDPTerminationReason reason = CONTINUE_ITERATING;
  DSDPSolutionType type = DSDP_PDUNKNOWN;
  DSDPStopReason(dsdp.get(), &reason);
  DSDPGetSolutionType(dsdp.get(), &type);
  res.stop_reason = solve_info == 0 ? reason_text(reason) : "DSDPSolve error " + std::to_string(solve_info);
  res.solution_type = type_text(type);
  read_objectives(dsdp.get(), res);
  res.y.resize(m);
  check(DSDPGetY(dsdp.get(), res.y.data(), m), "DSDPGetY");
  res.usable = solve_info == 0 && type != DSDP_UNBOUNDED && type != DSDP_INFEASIBLE && res.y.allFinite() &&
               (reason == DSDP_CONVERGED || res.relative_gap <= s.accept_gap);
  return res;
}

}  // namespace tsmpc::tuning
