#pragma once
// The largest model a model file may describe, stated once. No Eigen here, so the DDS layer can
// size its bounded sequences from it when the services read model files.

namespace tsmpc::model {

inline constexpr int kMaxStates = 32;
inline constexpr int kMaxInputs = 16;
inline constexpr int kMaxOutputs = 16;
inline constexpr int kMaxPremises = 6;
inline constexpr int kMaxVertices = 1 << kMaxPremises;  ///< 64 local models

}  // namespace tsmpc::model
