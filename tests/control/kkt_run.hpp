#pragma once
// The closed loop stepped here, controller by controller, with every local QP held to its KKT
// conditions (qp/kkt.hpp, independent of the solver) after each update. Shared by the tests of
// the quad-tilt-wing and of the quadruple tank.
#include <gtest/gtest.h>

#include "control/closed_loop.hpp"
#include "qp/kkt.hpp"

namespace tsmpc::test {

/// Runs `steps` samples of cfg's loop (CVODE plant, the model's memberships, the blend) and adds
/// to `active` the number of nonzero multipliers seen (active constraint rows).
inline void expect_kkt_along_run(const control::SystemConfig& cfg, int steps, long& active) {
  using namespace tsmpc::control;
  auto ctl = make_controllers(cfg, cfg.tuning);
  CvodePlant plant(*cfg.model, cfg.integrator);
  const MembershipMap memberships(*cfg.model);
  const int nv = cfg.model->nv();
  ASSERT_EQ(ctl.size(), static_cast<std::size_t>(nv));
  StateVec x = cfg.scenario.x0, x_prev = x;
  InputVec u_prev = cfg.scenario.u_prev0;
  for (int k = 0; k < steps; ++k) {
    const MpcInput in{x, x_prev, u_prev, cfg.scenario.reference_at(k)};
    std::vector<InputVec> ul(static_cast<std::size_t>(nv));
    for (std::size_t j = 0; j < ul.size(); ++j) {
      LocalControl out;
      ASSERT_EQ(ctl[j]->update(in, out), UpdateStatus::Ok) << "k=" << k << " region " << j + 1;
      const auto& m = *ctl[j];
      const auto rep = qp::check_kkt(m.hessian(), m.last_gradient(), m.constraint_matrix(), m.last_lower(),
                                     m.last_upper(), m.solver().x(), m.solver().y());
      EXPECT_LT(rep.max(), 1e-8) << "k=" << k << " region " << j + 1;
      active += (m.solver().y().array() != 0.0).count();
      ul[j] = out.u;
    }
    const BlendResult b = blend(memberships(x).mu, ul, all_regions(nv), u_prev);
    ASSERT_FALSE(b.degraded) << "k=" << k;
    x_prev = x;
    x = plant.advance(x, b.u, cfg.scenario.Ts);
    u_prev = b.u;
  }
}

}  // namespace tsmpc::test
