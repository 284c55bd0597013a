#include "control/noise.hpp"

#include <cmath>
#include <numbers>

namespace tsmpc::control {

double NormalSource::uniform() {
  // (m + 0.5) / 2^53 for the top 53 bits m: never 0 or 1, so log() below is finite.
  return (static_cast<double>(gen_() >> 11) + 0.5) * 0x1.0p-53;
}

double NormalSource::next() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double r = std::sqrt(-2.0 * std::log(uniform()));
  const double a = 2.0 * std::numbers::pi * uniform();
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

}  // namespace tsmpc::control
