#pragma once
// The Eigen types the loop carries, sized by the model at run time (model::Model's nx, nu, ny, np,
// nv) within the limits stated once in model/limits.hpp. Their storage is inline (Eigen's
// maximum-size matrices), so the per-step path never allocates whatever the model.
#include <Eigen/Dense>
#include <cstdint>

#include "model/limits.hpp"

namespace tsmpc::control {

using model::kMaxInputs;
using model::kMaxOutputs;
using model::kMaxPremises;
using model::kMaxStates;
using model::kMaxVertices;

template <int MaxRows>
using BoundedVec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, MaxRows, 1>;
template <int MaxRows, int MaxCols>
using BoundedMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxRows, MaxCols>;

using StateVec = BoundedVec<kMaxStates>;     ///< x, nx entries
using InputVec = BoundedVec<kMaxInputs>;     ///< u, du, disturbances: nu entries
using OutputVec = BoundedVec<kMaxOutputs>;   ///< y, y_des: ny entries
using PremiseVec = BoundedVec<kMaxPremises>; ///< z: np entries
using Weights = BoundedVec<kMaxVertices>;    ///< mu: nv entries, one per T-S vertex
using StateMat = BoundedMat<kMaxStates, kMaxStates>;    ///< A: nx x nx
using InputMat = BoundedMat<kMaxStates, kMaxInputs>;    ///< B: nx x nu
using OutputMat = BoundedMat<kMaxOutputs, kMaxStates>;  ///< C: ny x nx

/// Bit j set: vertex (region) j + 1. Holds kMaxVertices bits.
using RegionMask = std::uint64_t;
static_assert(kMaxVertices <= 64, "RegionMask holds one bit per vertex");
/// Every region of a model with nv vertices.
constexpr RegionMask all_regions(int nv) { return nv >= 64 ? ~RegionMask{0} : (RegionMask{1} << nv) - 1u; }

}  // namespace tsmpc::control
