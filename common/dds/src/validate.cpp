#include <tsmpc/dds/validate.hpp>

namespace tsmpc::dds {

std::optional<std::string> invalid(const tsmpc::msg::PlantState& s) {
  if (!std::isfinite(s.t())) return "non-finite t";
  if (!all_finite(s.x())) return "non-finite x";
  if (!all_finite(s.x_prev())) return "non-finite x_prev";
  if (!all_finite(s.u_prev())) return "non-finite u_prev";
  if (!all_finite(s.y_des())) return "non-finite y_des";
  if (!all_finite(s.x_true())) return "non-finite x_true";
  if (!all_finite(s.disturbance())) return "non-finite disturbance";
  return std::nullopt;
}

std::optional<std::string> invalid(const tsmpc::msg::Membership& m) {
  if (!all_finite(m.theta())) return "non-finite theta";
  if (!all_finite(m.mu())) return "non-finite mu";
  for (double v : m.mu())
    if (v < 0.0 || v > 1.0) return "weight outside [0,1]";
  return std::nullopt;
}

std::optional<std::string> invalid(const tsmpc::msg::LocalControl& l) {
  if (!region_in_range(l.region())) return "region " + std::to_string(int(l.region())) + " out of range 1..4";
  if (!all_finite(l.u())) return "non-finite u";
  if (!all_finite(l.du())) return "non-finite du";
  if (!std::isfinite(l.solve_us())) return "non-finite solve_us";
  return std::nullopt;
}

std::optional<std::string> invalid(const tsmpc::msg::Command& c) {
  if (!all_finite(c.u())) return "non-finite u";
  if (c.regions_mask() > 0x0F) return "regions_mask has bits beyond region 4";
  return std::nullopt;
}

std::optional<std::string> check_step(uint32_t got, uint32_t expected) {
  if (got == expected) return std::nullopt;
  return "step " + std::to_string(got) + " != expected " + std::to_string(expected);
}

const char* to_string(tsmpc::msg::RunEventKind kind) {
  using K = tsmpc::msg::RunEventKind;
  switch (kind) {
    case K::EVENT_START: return "start";
    case K::EVENT_STOP: return "stop";
    case K::EVENT_FAULT: return "fault";
    case K::EVENT_DEADLINE_MISS: return "deadline_miss";
    case K::EVENT_CONTROLLER_CHANGE: return "controller_change";
    case K::EVENT_REFUSED_MESSAGE: return "refused_message";
    case K::EVENT_READY: return "ready";
    case K::EVENT_LATE_SAMPLE: return "late_sample";
    case K::EVENT_DEGRADED: return "degraded";
    case K::EVENT_OUTSIDE_REGION: return "outside_region";
    case K::EVENT_INTRUSION: return "intrusion";
    case K::EVENT_INSECURE_NETWORK: return "insecure_network";
    case K::EVENT_WRITTEN: return "written";
    case K::EVENT_VIEWED: return "viewed";
  }
  return "unknown";
}

bool is_diagnostic(tsmpc::msg::RunEventKind kind) {
  using K = tsmpc::msg::RunEventKind;
  switch (kind) {
    case K::EVENT_DEADLINE_MISS:
    case K::EVENT_REFUSED_MESSAGE:
    case K::EVENT_LATE_SAMPLE:
    case K::EVENT_DEGRADED:
    case K::EVENT_OUTSIDE_REGION:
      return true;
    case K::EVENT_START:
    case K::EVENT_STOP:
    case K::EVENT_FAULT:
    case K::EVENT_CONTROLLER_CHANGE:
    case K::EVENT_READY:
    case K::EVENT_INTRUSION:         // once per foreign writer
    case K::EVENT_INSECURE_NETWORK:  // once per service
    case K::EVENT_WRITTEN:           // once per loop writer
    case K::EVENT_VIEWED:            // once per observer and run
      return false;
  }
  return false;
}

const char* to_string(tsmpc::msg::Method method) {
  using M = tsmpc::msg::Method;
  switch (method) {
    case M::METHOD_ANALYTICAL: return "analytical";
    case M::METHOD_METAHEURISTIC: return "metaheuristic";
    case M::METHOD_MANUAL: return "manual";
  }
  return "unknown";
}

}  // namespace tsmpc::dds
