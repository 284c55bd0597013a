#include "control/blend.hpp"

namespace tsmpc::control {

BlendResult blend(const Weights& mu, std::span<const InputVec> u_local, RegionMask available, const InputVec& u_prev) {
  BlendResult r;
  const int nv = static_cast<int>(mu.size());
  r.weights.setZero(nv);
  r.u.setZero(u_prev.size());
  available &= all_regions(static_cast<int>(u_local.size()));  // a region without a command is missing
  double used = 0.0;
  for (int j = 0; j < nv; ++j) {
    const bool present = (available >> j) & 1u;
    if (present) used += mu[j];
    else if (mu[j] > 0.0) r.degraded = true;
  }
  if (used <= 0.0) {
    r.u = u_prev;
    r.du.setZero(u_prev.size());
    r.held = true;
    r.degraded = true;
    return r;
  }
  // Full set: use mu as given (no division), so the nominal path is exactly eq. (2).
  const double scale = r.degraded ? 1.0 / used : 1.0;
  for (int j = 0; j < nv; ++j) {
    if (!((available >> j) & 1u)) continue;
    r.weights[j] = mu[j] * scale;
    r.u += r.weights[j] * u_local[static_cast<std::size_t>(j)];
    r.regions_mask |= RegionMask{1} << j;
  }
  r.du = r.u - u_prev;
  return r;
}

}  // namespace tsmpc::control
