#pragma once
// What a loop class reports besides its own outputs: run events, refused samples and log lines.
// A service passes its ServiceContext (svc::ContextReporter); a test records them.
#include <chrono>
#include <cstdint>
#include <string>

#include "deploy/log_rate.hpp"
#include "tsmpc.h"  // the IDL's value types (RunEventKind, samples); no DDS entity

namespace tsmpc::loop {

using Clock = std::chrono::steady_clock;

enum class Level { info, warn, error };

// Per-step path (docs/architecture.md): no method. A loop class reports only what is not the
// on-time path (refusals, late samples, misses, faults, controller changes), and a report allocates.
class Reporter {
 public:
  virtual ~Reporter() = default;
  // Publishes a RunEvent; the service fills in the run id and the source (ServiceContext::event).
  virtual void event(tsmpc::msg::RunEvent e) = 0;
  void event(tsmpc::msg::RunEventKind kind, uint32_t step, const std::string& text) {
    tsmpc::msg::RunEvent e;
    e.kind(kind);
    e.step(step);
    e.text(text.substr(0, 512));
    event(std::move(e));
  }
  // A sample not acted on (ServiceContext::refuse: logged, counted, an event).
  virtual void refuse(const char* topic, uint32_t step, const std::string& reason) = 0;
  virtual void log(Level level, const std::string& text) = 0;
};

// Repeated conditions are logged the first 20 times, then every 1000th (events are not limited).
const char* to_string(Level level);

// Shortest round-trip text of a double, as the services' fmt "{}" prints it (5 -> "5").
std::string number(double v);

using deploy::worth_logging;  // the services' log rate limit (deploy/log_rate.hpp)

}  // namespace tsmpc::loop
