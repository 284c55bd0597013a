#pragma once
// The TSMPC blend of eq. (2): u(k) = sum_j mu_j u_j(k), with u_j(k) = u(k-1) + du_j(k).
// Every local QP bounds u and du around the same u(k-1) and the weights are convex, so the
// blend satisfies the input and rate bounds too. Used by the in-process loop and the blender.
#include <cstdint>

#include "control/types.hpp"

namespace tsmpc::control {

struct BlendResult {
  Vec3 u = Vec3::Zero();        ///< blended command u(k)
  Vec3 du = Vec3::Zero();       ///< u(k) - u(k-1)
  Weights weights{};            ///< weights actually used (renormalised when degraded)
  std::uint8_t regions_mask = 0;  ///< bit j-1 set when region j contributed
  bool degraded = false;        ///< some region with non-zero weight did not answer
  bool held = false;            ///< no weight could be used: u(k) = u(k-1)
};

/// Real-time. `available` has bit j set when u_local[j] (0-based region j) is present. Missing
/// regions are handled by renormalising the weights over those that answered; if no answering
/// region has weight, the command is held (du = 0). Both cases are flagged as degraded.
BlendResult blend(const Weights& mu, const std::array<Vec3, kRegions>& u_local, std::uint8_t available,
                  const Vec3& u_prev);

inline constexpr std::uint8_t kAllRegions = (1u << kRegions) - 1u;

}  // namespace tsmpc::control
