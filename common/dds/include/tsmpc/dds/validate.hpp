#pragma once
// Validation of received samples against the run's model: the sizes of their vectors, NaN/Inf,
// the region's range. Each returns the reason a sample must be refused, or nullopt when it is
// acceptable. Step checks depend on the reader's state and are done in the services with
// check_step(). Per-step path: yes (no allocation unless a sample is refused).
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <tsmpc/dds/topics.hpp>

namespace tsmpc::dds {

/// The sizes of the model a deployment flies (loop::message_sizes(model)): what every vector of
/// a loop sample must hold.
struct MessageSizes {
  std::uint32_t states = 0;    ///< PlantState.x, x_prev, x_true
  std::uint32_t inputs = 0;    ///< PlantState.u_prev, disturbance; LocalControl.u, du; Command.u
  std::uint32_t outputs = 0;   ///< PlantState.y_des, y
  std::uint32_t premises = 0;  ///< Membership.theta
  std::uint32_t vertices = 0;  ///< Membership.mu; regions 1..vertices
  bool operator==(const MessageSizes&) const = default;
};

inline bool all_finite(const std::vector<double>& a) {
  for (double v : a)
    if (!std::isfinite(v)) return false;
  return true;
}

inline bool region_in_range(int region, const MessageSizes& n) {
  return region >= 1 && static_cast<std::uint32_t>(region) <= n.vertices;
}

std::optional<std::string> invalid(const tsmpc::msg::PlantState& s, const MessageSizes& n);
std::optional<std::string> invalid(const tsmpc::msg::Membership& m, const MessageSizes& n);
std::optional<std::string> invalid(const tsmpc::msg::LocalControl& l, const MessageSizes& n);
std::optional<std::string> invalid(const tsmpc::msg::Command& c, const MessageSizes& n);

// Expected exactly `expected`: nullopt or "step 7 != expected 5".
std::optional<std::string> check_step(uint32_t got, uint32_t expected);

}  // namespace tsmpc::dds
