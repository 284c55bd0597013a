#pragma once
// The TSMPC blend of eq. (2): u(k) = sum_j mu_j u_j(k), with u_j(k) = u(k-1) + du_j(k).
// Every local QP bounds u and du around the same u(k-1) and the weights are convex, so the
// blend satisfies the input and rate bounds too. Used by the in-process loop and the blender.
#include <cstdint>
#include <span>

#include "control/types.hpp"

namespace tsmpc::control {

struct BlendResult {
  InputVec u;                ///< blended command u(k)
  InputVec du;               ///< u(k) - u(k-1)
  Weights weights;           ///< weights actually used (renormalised when degraded), one per region
  RegionMask regions_mask = 0;  ///< bit j-1 set when region j contributed
  bool degraded = false;     ///< some region with non-zero weight did not answer
  bool held = false;         ///< no weight could be used: u(k) = u(k-1)
};

/// Real-time (no allocation). mu has one weight per region and u_local one command per region
/// (0-based region j); `available` has bit j set when u_local[j] is present. Missing regions are
/// handled by renormalising the weights over those that answered; if no answering region has
/// weight, the command is held (du = 0). Both cases are flagged as degraded.
BlendResult blend(const Weights& mu, std::span<const InputVec> u_local, RegionMask available, const InputVec& u_prev);

}  // namespace tsmpc::control
