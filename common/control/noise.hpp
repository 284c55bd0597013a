#pragma once
// Seeded Gaussian noise that is the same sequence on every machine and standard library:
// std::mt19937_64 (its output is fixed by the C++ standard), 53-bit uniforms in (0, 1), and the
// Box-Muller transform written out here (std::normal_distribution is implementation-defined).
#include <cstdint>
#include <random>

namespace tsmpc::control {

class NormalSource {
 public:
  explicit NormalSource(std::uint64_t seed) : gen_(seed) {}
  /// One N(0, 1) draw. Real-time safe (no allocation). Draws come in Box-Muller pairs
  /// (r cos t, r sin t), the second one kept for the next call.
  double next();
  /// A uniform in (0, 1): the top 53 bits of one mt19937_64 output, offset by half a step.
  double uniform();

 private:
  std::mt19937_64 gen_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace tsmpc::control
