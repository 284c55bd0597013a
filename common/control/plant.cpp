#include "control/plant.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <stdexcept>
#include <string>

namespace tsmpc::control {

namespace {
struct RhsData {
  VehicleParams params;
  Vec3 u = Vec3::Zero();
};

int rhs(sunrealtype /*t*/, N_Vector y, N_Vector ydot, void* user) {
  const auto* d = static_cast<const RhsData*>(user);
  const Eigen::Map<const Vec6> x(N_VGetArrayPointer(y));
  Eigen::Map<Vec6>(N_VGetArrayPointer(ydot)) = attitude_rhs(d->params, x, d->u);
  return 0;
}

void check(int flag, const char* what) {
  if (flag < 0) throw std::runtime_error(std::string("CVODE ") + what + " failed with flag " + std::to_string(flag));
}
}  // namespace

struct CvodePlant::Impl {
  SUNContext ctx = nullptr;
  N_Vector y = nullptr;
  void* mem = nullptr;
  SUNNonlinearSolver nls = nullptr;
  RhsData data;
  long steps = 0;
  ~Impl() {
    if (mem) CVodeFree(&mem);
    if (nls) SUNNonlinSolFree(nls);
    if (y) N_VDestroy(y);
    if (ctx) SUNContext_Free(&ctx);
  }
};

CvodePlant::CvodePlant(const VehicleParams& params, const IntegratorSettings& s) : impl_(std::make_unique<Impl>()) {
  validate(params);
  if (!(s.rtol > 0) || !(s.atol > 0) || s.max_steps <= 0)
    throw std::invalid_argument("integrator: rtol, atol and max_steps must be > 0");
  auto& I = *impl_;
  I.data.params = params;
  check(SUNContext_Create(nullptr, &I.ctx), "SUNContext_Create");
  I.y = N_VNew_Serial(kNx, I.ctx);
  if (!I.y) throw std::runtime_error("CVODE: N_VNew_Serial failed");
  N_VConst(0.0, I.y);
  I.mem = CVodeCreate(CV_ADAMS, I.ctx);
  if (!I.mem) throw std::runtime_error("CVODE: CVodeCreate failed");
  check(CVodeInit(I.mem, rhs, 0.0, I.y), "CVodeInit");
  check(CVodeSStolerances(I.mem, s.rtol, s.atol), "CVodeSStolerances");
  check(CVodeSetUserData(I.mem, &I.data), "CVodeSetUserData");
  check(CVodeSetMaxNumSteps(I.mem, s.max_steps), "CVodeSetMaxNumSteps");
  I.nls = SUNNonlinSol_FixedPoint(I.y, 0, I.ctx);
  if (!I.nls) throw std::runtime_error("CVODE: SUNNonlinSol_FixedPoint failed");
  check(CVodeSetNonlinearSolver(I.mem, I.nls), "CVodeSetNonlinearSolver");
}

CvodePlant::~CvodePlant() = default;

Vec6 CvodePlant::advance(const Vec6& x, const Vec3& u, double dt) {
  if (!x.allFinite() || !u.allFinite() || !(dt > 0))
    throw std::invalid_argument("plant: non-finite state/command or non-positive dt");
  auto& I = *impl_;
  I.data.u = u;
  Eigen::Map<Vec6>(N_VGetArrayPointer(I.y)) = x;
  check(CVodeReInit(I.mem, 0.0, I.y), "CVodeReInit");
  check(CVodeSetStopTime(I.mem, dt), "CVodeSetStopTime");
  sunrealtype t = 0.0;
  check(CVode(I.mem, dt, I.y, &t, CV_NORMAL), "CVode");
  long n = 0;
  CVodeGetNumSteps(I.mem, &n);
  I.steps += n;
  return Eigen::Map<const Vec6>(N_VGetArrayPointer(I.y));
}

long CvodePlant::total_steps() const { return impl_->steps; }

Vec6 rk4_advance(const VehicleParams& p, const Vec6& x0, const Vec3& u, double dt, int substeps) {
  Vec6 x = x0;
  const double h = dt / substeps;
  for (int i = 0; i < substeps; ++i) {
    const Vec6 k1 = attitude_rhs(p, x, u);
    const Vec6 k2 = attitude_rhs(p, x + 0.5 * h * k1, u);
    const Vec6 k3 = attitude_rhs(p, x + 0.5 * h * k2, u);
    const Vec6 k4 = attitude_rhs(p, x + h * k3, u);
    x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}

}  // namespace tsmpc::control
