#include "tuning/erank.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

namespace tsmpc::tuning {

EffectiveRank effective_rank_of_spectrum(const Eigen::VectorXd& sigma) {
  if (sigma.size() == 0) throw std::invalid_argument("effective_rank: empty spectrum");
  for (Eigen::Index i = 0; i < sigma.size(); ++i)
    if (!std::isfinite(sigma[i]) || sigma[i] < 0.0)
      throw std::invalid_argument("effective_rank: singular values must be finite and >= 0");
  EffectiveRank r;
  r.sigma = sigma;
  std::sort(r.sigma.data(), r.sigma.data() + r.sigma.size(), std::greater<>());
  const double total = r.sigma.sum();
  if (!(total > 0.0)) throw std::invalid_argument("effective_rank: all singular values are 0");
  r.p = r.sigma / total;
  r.entropy = 0.0;
  for (Eigen::Index k = 0; k < r.p.size(); ++k)
    if (r.p[k] > 0.0) r.entropy -= r.p[k] * std::log(r.p[k]);
  r.erank = std::exp(r.entropy);
  return r;
}

EffectiveRank effective_rank(const Eigen::MatrixXd& M) {
  return effective_rank_of_spectrum(Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues());
}

}  // namespace tsmpc::tuning
