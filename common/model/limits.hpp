#pragma once
// The largest model a model file may describe. The DDS messages' sequence bounds
// (idl/tsmpc.idl) are asserted equal to these in tsmpc/dds/topics.hpp. No Eigen here.

namespace tsmpc::model {

inline constexpr int kMaxStates = 32;
inline constexpr int kMaxInputs = 16;
inline constexpr int kMaxOutputs = 16;
inline constexpr int kMaxPremises = 6;
inline constexpr int kMaxVertices = 1 << kMaxPremises;  ///< 64 local models
inline constexpr int kMaxNameLength = 32;  ///< characters of a name or a unit (RunInfo's channels)

}  // namespace tsmpc::model
