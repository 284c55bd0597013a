#pragma once
// Validation of received samples: NaN/Inf, region range. Each returns the reason a sample must
// be refused, or nullopt when it is acceptable. Step checks depend on the reader's state and
// are done in the services with check_step().
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include <tsmpc/dds/topics.hpp>

namespace tsmpc::dds {

template <std::size_t N>
bool all_finite(const std::array<double, N>& a) {
  for (double v : a)
    if (!std::isfinite(v)) return false;
  return true;
}

inline bool region_in_range(int region) { return region >= 1 && region <= kRegions; }

std::optional<std::string> invalid(const tsmpc::msg::PlantState& s);
std::optional<std::string> invalid(const tsmpc::msg::Membership& m);
std::optional<std::string> invalid(const tsmpc::msg::LocalControl& l);
std::optional<std::string> invalid(const tsmpc::msg::Command& c);

// Expected exactly `expected`: nullopt or "step 7 != expected 5".
std::optional<std::string> check_step(uint32_t got, uint32_t expected);

}  // namespace tsmpc::dds
