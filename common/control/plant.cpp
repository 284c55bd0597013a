#include "control/plant.hpp"

#include "control/cvode_session.hpp"
#include "model/evaluator.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <stdexcept>
#include <string>

namespace tsmpc::control {

namespace {
struct RhsData {
  model::Evaluator f;
  InputVec u;
};

int rhs(sunrealtype /*t*/, N_Vector y, N_Vector ydot, void* user) {
  const auto* d = static_cast<const RhsData*>(user);
  const int nx = d->f.nx();
  Eigen::Map<Eigen::VectorXd> dx(N_VGetArrayPointer(ydot), nx);
  d->f.rhs(Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(y), nx), d->u, dx);
  return 0;
}

void check(int flag, const char* what) {
  if (flag < 0) throw std::runtime_error(std::string("CVODE ") + what + " failed with flag " + std::to_string(flag));
}
}  // namespace

namespace detail {

CvodeSession::CvodeSession(int n, CVRhsFn f, void* user, const IntegratorSettings& s) : n_(n) {
  if (!(s.rtol > 0) || !(s.atol > 0) || s.max_steps <= 0)
    throw std::invalid_argument("integrator: rtol, atol and max_steps must be > 0");
  try {
    check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
    y_ = N_VNew_Serial(n, ctx_);
    if (!y_) throw std::runtime_error("CVODE: N_VNew_Serial failed");
    N_VConst(0.0, y_);
    mem_ = CVodeCreate(CV_ADAMS, ctx_);
    if (!mem_) throw std::runtime_error("CVODE: CVodeCreate failed");
    check(CVodeInit(mem_, f, 0.0, y_), "CVodeInit");
    check(CVodeSStolerances(mem_, s.rtol, s.atol), "CVodeSStolerances");
    check(CVodeSetUserData(mem_, user), "CVodeSetUserData");
    check(CVodeSetMaxNumSteps(mem_, s.max_steps), "CVodeSetMaxNumSteps");
    nls_ = SUNNonlinSol_FixedPoint(y_, 0, ctx_);
    if (!nls_) throw std::runtime_error("CVODE: SUNNonlinSol_FixedPoint failed");
    check(CVodeSetNonlinearSolver(mem_, nls_), "CVodeSetNonlinearSolver");
  } catch (...) {
    release();  // the destructor does not run for a constructor that throws
    throw;
  }
}

CvodeSession::~CvodeSession() { release(); }

void CvodeSession::release() noexcept {
  if (mem_) CVodeFree(&mem_);
  if (nls_) SUNNonlinSolFree(nls_);
  if (y_) N_VDestroy(y_);
  if (ctx_) SUNContext_Free(&ctx_);
  mem_ = nullptr;
  nls_ = nullptr;
  y_ = nullptr;
  ctx_ = nullptr;
}

long CvodeSession::integrate(double* y, double dt) {
  double* v = N_VGetArrayPointer(y_);
  for (int i = 0; i < n_; ++i) v[i] = y[i];
  check(CVodeReInit(mem_, 0.0, y_), "CVodeReInit");
  check(CVodeSetStopTime(mem_, dt), "CVodeSetStopTime");
  sunrealtype t = 0.0;
  check(CVode(mem_, dt, y_, &t, CV_NORMAL), "CVode");
  long steps = 0;
  CVodeGetNumSteps(mem_, &steps);
  for (int i = 0; i < n_; ++i) y[i] = v[i];
  return steps;
}

}  // namespace detail

struct CvodePlant::Impl {
  RhsData data;
  detail::CvodeSession session;
  long steps = 0;
  Impl(model::Evaluator f, const IntegratorSettings& s) : data{std::move(f), {}}, session(data.f.nx(), rhs, &data, s) {
    data.u.setZero(data.f.nu());
  }
};

CvodePlant::CvodePlant(const model::Model& m, const IntegratorSettings& s,
                       const std::vector<std::pair<std::string, double>>& values) {
  impl_ = std::make_unique<Impl>(model::Evaluator(m, values), s);
}

CvodePlant::~CvodePlant() = default;

StateVec CvodePlant::advance(const StateVec& x, const InputVec& u, double dt) {
  auto& I = *impl_;
  if (x.size() != I.data.f.nx() || u.size() != I.data.f.nu())
    throw std::invalid_argument("plant: a state of " + std::to_string(x.size()) + " and a command of " +
                                std::to_string(u.size()) + " entries for a model of " + std::to_string(I.data.f.nx()) +
                                " states and " + std::to_string(I.data.f.nu()) + " inputs");
  if (!x.allFinite() || !u.allFinite() || !(dt > 0))
    throw std::invalid_argument("plant: non-finite state/command or non-positive dt");
  I.data.u = u;
  StateVec y = x;
  I.steps += I.session.integrate(y.data(), dt);
  return y;
}

long CvodePlant::total_steps() const { return impl_->steps; }

}  // namespace tsmpc::control
