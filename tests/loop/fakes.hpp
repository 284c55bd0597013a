#pragma once
// Test doubles for the loop classes: a reporter that keeps everything, and a clock the test moves.
#include <string>
#include <vector>

#include "control/config.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::loop::test {

struct Refusal {
  std::string topic;
  uint32_t step;
  std::string reason;
};

class RecordingReporter : public Reporter {
 public:
  using Reporter::event;
  void event(tsmpc::msg::RunEvent e) override { events.push_back(std::move(e)); }
  void refuse(const char* topic, uint32_t step, const std::string& reason) override {
    refusals.push_back({topic, step, reason});
  }
  void log(Level level, const std::string& text) override { logs.push_back(std::string(to_string(level)) + " " + text); }

  int count(tsmpc::msg::RunEventKind kind) const {
    int n = 0;
    for (const auto& e : events) n += e.kind() == kind;
    return n;
  }
  std::vector<tsmpc::msg::RunEvent> events;
  std::vector<Refusal> refusals;
  std::vector<std::string> logs;
};

// Starts at an arbitrary epoch; the test advances it explicitly.
class FakeClock {
 public:
  Clock::time_point now() const { return now_; }
  void advance(Clock::duration d) { now_ += d; }

 private:
  Clock::time_point now_ = Clock::time_point() + std::chrono::hours(1);
};

// The plant's state at step k of cfg's scenario standing at its start (x = x_prev = x0,
// u_prev = u_prev0, the reference at k).
inline tsmpc::msg::PlantState scenario_state(const control::SystemConfig& cfg, uint32_t k, const std::string& run_id) {
  tsmpc::msg::PlantState s;
  s.run_id(run_id);
  s.step(k);
  const control::StateVec& x = cfg.scenario.x0;
  const control::InputVec& u = cfg.scenario.u_prev0;
  s.x({x[0], x[1], x[2], x[3], x[4], x[5]});
  s.x_prev(s.x());
  s.u_prev({u[0], u[1], u[2]});
  const control::OutputVec y = cfg.scenario.reference_at(static_cast<int>(k));
  s.y_des({y[0], y[1], y[2]});
  return s;
}

}  // namespace tsmpc::loop::test
