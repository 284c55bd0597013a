#pragma once
// The sizes the run database's schema 3 and the analysis of its runs assume (the
// quad-tilt-wing's); the recorder refuses a run of another model by name. The control code and
// the DDS messages are sized by the model and never read these.

namespace tsmpc::control {

inline constexpr int kNx = 6;          ///< states in PlantState.x
inline constexpr int kNu = 3;          ///< inputs in LocalControl.u and Command.u
inline constexpr int kNy = 3;          ///< outputs in PlantState.y_des
inline constexpr int kRegions = 4;     ///< weights in Membership.mu, regions in regions_mask

}  // namespace tsmpc::control
