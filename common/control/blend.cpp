#include "control/blend.hpp"

namespace tsmpc::control {

BlendResult blend(const Weights& mu, const std::array<Vec3, kRegions>& u_local, std::uint8_t available,
                  const Vec3& u_prev) {
  BlendResult r;
  double used = 0.0;
  for (int j = 0; j < kRegions; ++j) {
    const bool present = (available >> j) & 1u;
    if (present) used += mu[j];
    else if (mu[j] > 0.0) r.degraded = true;
  }
  if (used <= 0.0) {
    r.u = u_prev;
    r.held = true;
    r.degraded = true;
    return r;
  }
  // Full set: use mu as given (no division), so the nominal path is exactly eq. (2).
  const double scale = r.degraded ? 1.0 / used : 1.0;
  for (int j = 0; j < kRegions; ++j) {
    if (!((available >> j) & 1u)) continue;
    r.weights[j] = mu[j] * scale;
    r.u += r.weights[j] * u_local[j];
    r.regions_mask |= static_cast<std::uint8_t>(1u << j);
  }
  r.du = r.u - u_prev;
  return r;
}

}  // namespace tsmpc::control
