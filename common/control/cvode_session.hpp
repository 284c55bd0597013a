#pragma once
// One CVODE integrator (Adams-Moulton, fixed-point iteration) over an n-vector, owned with RAII.
// Internal to the control library: CvodePlant and SimulatedPlant integrate through it. Each call
// restarts the integrator at local time 0 (CVodeReInit), since inputs jump at sample boundaries
// and between pieces of a sample.
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>

#include "control/plant.hpp"

namespace tsmpc::control::detail {

class CvodeSession {
 public:
  /// Not real-time. rhs(t, y, ydot, user) with t the local time of the piece being integrated.
  CvodeSession(int n, CVRhsFn rhs, void* user, const IntegratorSettings& settings);
  ~CvodeSession();
  CvodeSession(const CvodeSession&) = delete;
  CvodeSession& operator=(const CvodeSession&) = delete;

  /// Integrates y (n values, in place) over local time [0, dt]. Throws std::runtime_error with
  /// CVODE's flag on failure. Returns CVODE's internal steps.
  long integrate(double* y, double dt);

 private:
  void release() noexcept;
  int n_;
  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr;
  void* mem_ = nullptr;
  SUNNonlinearSolver nls_ = nullptr;
};

}  // namespace tsmpc::control::detail
