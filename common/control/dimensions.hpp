#pragma once
// The fixed array sizes of the DDS messages (idl/tsmpc.idl), checked against the IDL in
// tsmpc/dds/topics.hpp: the distributed loop carries models of exactly these sizes (the
// quad-tilt-wing's) and the services refuse others by name. The control code is sized by the
// model (control/types.hpp) and never reads these. No Eigen here, so the DDS layer can include it.

namespace tsmpc::control {

inline constexpr int kNx = 6;          ///< states in PlantState.x
inline constexpr int kNu = 3;          ///< inputs in LocalControl.u and Command.u
inline constexpr int kNy = 3;          ///< outputs in PlantState.y_des
inline constexpr int kRegions = 4;     ///< weights in Membership.mu, regions in regions_mask

}  // namespace tsmpc::control
