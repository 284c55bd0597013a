#pragma once
// Effective rank of Roy & Vetterli (2007), the paper's ref. [9], used by sec. III-A:
//   p_k = sigma_k / sum_i sigma_i,  E = -sum_k p_k ln p_k  (0 ln 0 = 0),  erank = exp(E).
// Singular values sigma (not sigma^2), as the reference fixes.
#include <Eigen/Dense>

namespace tsmpc::tuning {

struct EffectiveRank {
  Eigen::VectorXd sigma;  ///< singular values, descending
  Eigen::VectorXd p;      ///< singular value distribution p_k
  double entropy = 0.0;   ///< Shannon entropy E, nats
  double erank = 0.0;     ///< exp(E), in [1, n]
};

/// From a list of singular values (any order, each >= 0, not all 0). Throws std::invalid_argument.
EffectiveRank effective_rank_of_spectrum(const Eigen::VectorXd& sigma);

/// From a matrix: its singular values by SVD.
EffectiveRank effective_rank(const Eigen::MatrixXd& M);

}  // namespace tsmpc::tuning
