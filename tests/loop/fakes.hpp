#pragma once
// Test doubles for the loop classes: a reporter that keeps everything, and a clock the test moves.
#include <string>
#include <vector>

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

}  // namespace tsmpc::loop::test
