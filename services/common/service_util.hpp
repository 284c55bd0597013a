#pragma once
// Small wiring helpers shared by the services: message <-> Eigen copies, step tracking, the
// stop/ready watcher on the RunEvent topic, loading the system configuration. No control math.
#include <array>
#include <map>
#include <cstdint>
#include <optional>
#include <set>
#include <string>

#include <tsmpc/dds/service.hpp>

#include "control/config.hpp"
#include "control/types.hpp"
#include "deploy/deployment.hpp"
#include "loop/arrays.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::svc {

namespace msg = tsmpc::msg;
using tsmpc::dds::Mode;

using tsmpc::loop::to_arr;  // message arrays <-> Eigen (loop/arrays.hpp)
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

// Takes the next plant state that is valid (tdds::invalid) and in step order (steps); every
// other one is refused (logged, counted, an event), never acted on. The first valid one binds
// the reader to its plant (admission.hpp). False when none is left.
inline bool take_state(tsmpc::dds::Reader<msg::PlantState>& r, StepTracker& steps, tsmpc::dds::ServiceContext& ctx,
                       msg::PlantState& s) {
  while (r.take(s)) {
    if (auto bad = tsmpc::dds::invalid(s)) {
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

// Reads the RunEvent topic: the plant's stop, everyone's ready.
class EventWatcher {
 public:
  explicit EventWatcher(tsmpc::dds::ParticipantPtr p) : p_(p), reader_(std::move(p), tsmpc::dds::qos::run_event_reader()) {}
  // Takes what arrived; returns true when the plant's stop event was seen. Only a participant
  // that announced itself as the plant of this deployment can stop the run (admission.hpp), and
  // only a READY from the participant of the service it names can bind a reader to it.
  bool poll() {
    msg::RunEvent e;
    while (reader_.take(e)) {
      const bool from_source = p_->announced_as(reader_.last_writer(), e.source().to_string());
      if (e.kind() == msg::RunEventKind::EVENT_READY) {
        ready_.insert(e.source().to_string());
        if (from_source)
          ready_from_.emplace(e.source().to_string(),
                              eprosima::fastrtps::rtps::iHandle2GUID(reader_.last_writer()).guidPrefix);
      }
      if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && from_source) stopped_ = true;
    }
    return stopped_;
  }
  bool stopped() const { return stopped_; }
  const std::set<std::string>& ready() const { return ready_; }
  // The participant that wrote `source`'s first READY event (binds the plant to the blender).
  std::optional<tsmpc::dds::GuidPrefix> ready_participant(const std::string& source) const {
    const auto it = ready_from_.find(source);
    if (it == ready_from_.end()) return std::nullopt;
    return it->second;
  }
  eprosima::fastdds::dds::StatusCondition& condition() { return reader_.condition(); }

 private:
  tsmpc::dds::ParticipantPtr p_;
  tsmpc::dds::Reader<msg::RunEvent> reader_;
  std::set<std::string> ready_;
  std::map<std::string, tsmpc::dds::GuidPrefix> ready_from_;
  bool stopped_ = false;
};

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

inline tsmpc::control::SystemConfig load_system(const std::string& path) {
  return tsmpc::control::load_system_config(path);  // throws ConfigError naming file and key
}

inline eprosima::fastdds::dds::StatusMask matched_mask() {
  return eprosima::fastdds::dds::StatusMask::publication_matched();
}

inline std::chrono::nanoseconds seconds(double s) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::duration<double>(s));
}

}  // namespace tsmpc::svc
