#include <tsmpc/dds/validate.hpp>

namespace tsmpc::dds {

namespace {

// "x has 5 values, not the model's 6 states", or "non-finite x".
std::optional<std::string> vector_fault(const char* field, const std::vector<double>& v, std::uint32_t n,
                                        const char* what) {
  if (v.size() != n)
    return std::string(field) + " has " + std::to_string(v.size()) + " values, not the model's " + std::to_string(n) +
           " " + what;
  if (!all_finite(v)) return std::string("non-finite ") + field;
  return std::nullopt;
}

}  // namespace

std::optional<std::string> invalid(const tsmpc::msg::PlantState& s, const MessageSizes& n) {
  if (!std::isfinite(s.t())) return "non-finite t";
  if (auto f = vector_fault("x", s.x(), n.states, "states")) return f;
  if (auto f = vector_fault("x_prev", s.x_prev(), n.states, "states")) return f;
  if (auto f = vector_fault("u_prev", s.u_prev(), n.inputs, "inputs")) return f;
  if (auto f = vector_fault("y_des", s.y_des(), n.outputs, "outputs")) return f;
  if (auto f = vector_fault("y", s.y(), n.outputs, "outputs")) return f;
  if (auto f = vector_fault("x_true", s.x_true(), n.states, "states")) return f;
  if (auto f = vector_fault("disturbance", s.disturbance(), n.inputs, "inputs")) return f;
  return std::nullopt;
}

std::optional<std::string> invalid(const tsmpc::msg::Membership& m, const MessageSizes& n) {
  if (auto f = vector_fault("theta", m.theta(), n.premises, "premises")) return f;
  if (auto f = vector_fault("mu", m.mu(), n.vertices, "vertices")) return f;
  for (double v : m.mu())
    if (v < 0.0 || v > 1.0) return "weight outside [0,1]";
  return std::nullopt;
}

std::optional<std::string> invalid(const tsmpc::msg::LocalControl& l, const MessageSizes& n) {
  if (!region_in_range(l.region(), n))
    return "region " + std::to_string(int(l.region())) + " out of range 1.." + std::to_string(n.vertices);
  if (auto f = vector_fault("u", l.u(), n.inputs, "inputs")) return f;
  if (auto f = vector_fault("du", l.du(), n.inputs, "inputs")) return f;
  if (!std::isfinite(l.solve_us())) return "non-finite solve_us";
  return std::nullopt;
}

std::optional<std::string> invalid(const tsmpc::msg::Command& c, const MessageSizes& n) {
  if (auto f = vector_fault("u", c.u(), n.inputs, "inputs")) return f;
  if (n.vertices < 64 && (c.regions_mask() >> n.vertices) != 0)
    return "regions_mask has bits beyond region " + std::to_string(n.vertices);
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
    case K::EVENT_WRITER_LOST: return "writer_lost";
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
    case K::EVENT_WRITER_LOST:       // once per lost writer; the blender reads it (run_event)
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
