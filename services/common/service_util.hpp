#pragma once
// Small wiring helpers shared by the services: message <-> Eigen copies, step tracking, loading
// the system configuration. No control math.
#include <array>
#include <cstdio>
#include <stdexcept>
#include <map>
#include <cstdint>
#include <optional>
#include <set>
#include <string>

#include <tsmpc/dds/run_events.hpp>
#include <tsmpc/dds/service.hpp>

#include "control/config.hpp"
#include "model/model.hpp"
#include "proc/exit_code.hpp"
#include "control/types.hpp"
#include "deploy/deployment.hpp"
#include "loop/arrays.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::svc {

namespace msg = tsmpc::msg;
using tsmpc::dds::Mode;

using tsmpc::loop::to_msg;  // message vectors <-> Eigen (loop/arrays.hpp)
using tsmpc::loop::to_vec;

// Lockstep: after the first accepted step every step must be the previous + 1.
// Realtime: steps must increase (gaps are samples we never saw; they are counted).
class StepTracker {
 public:
  explicit StepTracker(Mode mode) : mode_(mode) {}
  // nullopt = accepted (and remembered); otherwise the refusal reason.
  std::optional<std::string> accept(uint32_t step) {
    if (last_) {
      if (mode_ == Mode::lockstep && step != *last_ + 1)
        return "step " + std::to_string(step) + " != expected " + std::to_string(*last_ + 1);
      if (mode_ == Mode::realtime && step <= *last_)
        return "step " + std::to_string(step) + " not after " + std::to_string(*last_);
      if (step > *last_ + 1) gaps_ += step - *last_ - 1;
    }
    last_ = step;
    return std::nullopt;
  }
  std::optional<uint32_t> last() const { return last_; }
  uint64_t gaps() const { return gaps_; }

 private:
  Mode mode_;
  std::optional<uint32_t> last_;
  uint64_t gaps_ = 0;
};

// Takes the next plant state that is valid for the model (tdds::invalid) and in step order
// (steps); every other one is refused (logged, counted, an event), never acted on. The first
// valid one binds the reader to its plant (admission.hpp). False when none is left.
inline bool take_state(tsmpc::dds::Reader<msg::PlantState>& r, StepTracker& steps, tsmpc::dds::ServiceContext& ctx,
                       const tsmpc::dds::MessageSizes& sizes, msg::PlantState& s) {
  while (r.take(s)) {
    if (auto bad = tsmpc::dds::invalid(s, sizes)) {
      ctx.refuse(tsmpc::dds::topic::plant_state, s.step(), *bad);
      continue;
    }
    if (auto bad = steps.accept(s.step())) {
      ctx.refuse(tsmpc::dds::topic::plant_state, s.step(), *bad);
      continue;
    }
    r.bind_to_last_writer();  // the plant of the first valid state is the run's plant
    return true;
  }
  return false;
}

using tsmpc::dds::EventWatcher;  // the plant's stop, the services' READY (dds/run_events.hpp)

// The loop classes report through the service's context.
class ContextReporter : public tsmpc::loop::Reporter {
 public:
  explicit ContextReporter(tsmpc::dds::ServiceContext& ctx) : ctx_(ctx) {}
  using Reporter::event;
  void event(msg::RunEvent e) override { ctx_.event(std::move(e)); }
  void refuse(const char* topic, uint32_t step, const std::string& reason) override { ctx_.refuse(topic, step, reason); }
  void log(tsmpc::loop::Level level, const std::string& text) override {
    switch (level) {
      case tsmpc::loop::Level::info: ctx_.log().info("{}", text); break;
      case tsmpc::loop::Level::warn: ctx_.log().warn("{}", text); break;
      case tsmpc::loop::Level::error: ctx_.log().error("{}", text); break;
    }
  }

 private:
  tsmpc::dds::ServiceContext& ctx_;
};

/// A service's exit on the error `e` that ended it, after saying so on stderr: bad_input (2) for
/// what the user gave (a configuration, a model or tuning file, an option's value), which no
/// restart can mend, failure (1) for the rest (docs/operations.md, exit codes).
inline int exit_on_error(const char* program, const std::exception& e) {
  std::fprintf(stderr, "%s: error: %s\n", program, e.what());
  const bool input = dynamic_cast<const tsmpc::control::ConfigError*>(&e) ||
                     dynamic_cast<const tsmpc::model::ModelError*>(&e) || dynamic_cast<const std::invalid_argument*>(&e);
  return tsmpc::to_int(input ? tsmpc::ExitCode::bad_input : tsmpc::ExitCode::failure);
}

/// The system file; its model's vertices are the deployment's regions (o.regions: the
/// participant id, the secure LocalControl partitions; deployment_of). Throws ConfigError naming
/// the file and the key.
inline tsmpc::control::SystemConfig load_system(const std::string& path, tsmpc::dds::CommonOptions& o) {
  auto cfg = tsmpc::control::load_system_config(path);
  o.regions = cfg.model->nv();
  return cfg;
}

/// The deployment of the model load_system read.
inline tsmpc::deploy::Deployment deployment_of(const tsmpc::dds::CommonOptions& o) {
  return tsmpc::deploy::Deployment(o.regions);
}

/// A start-up count: an option's value when given (>= 0), else what the deployment derives.
inline int or_derived(int given, int derived) { return given >= 0 ? given : derived; }
/// The help of such an option.
inline std::string derived_help(const std::string& what) { return what + " (default: the deployment's, deploy/deployment.hpp)"; }

/// A loop sample whose vectors can hold the largest model's (taking a sample into it never
/// allocates).
template <class T>
T sample_buffer() {
  T s;
  tsmpc::loop::reserve_largest(s);
  return s;
}

inline eprosima::fastdds::dds::StatusMask matched_mask() {
  return eprosima::fastdds::dds::StatusMask::publication_matched();
}

inline std::chrono::nanoseconds seconds(double s) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::duration<double>(s));
}

}  // namespace tsmpc::svc
