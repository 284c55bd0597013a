#pragma once
// Test doubles for the loop classes: a reporter that keeps everything, and a clock the test moves.
#include <string>
#include <vector>

#include <tsmpc/dds/validate.hpp>

#include "control/config.hpp"
#include "loop/reporter.hpp"
#include "model/model_file.hpp"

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

// The plant's state at step k of cfg's scenario standing at its start (x = x_prev = x_true = x0,
// u_prev = u_prev0, the reference at k, no disturbance).
inline tsmpc::msg::PlantState scenario_state(const control::SystemConfig& cfg, uint32_t k, const std::string& run_id) {
  tsmpc::msg::PlantState s;
  s.run_id(run_id);
  s.step(k);
  const control::StateVec& x = cfg.scenario.x0;
  const control::InputVec& u = cfg.scenario.u_prev0;
  s.x(std::vector<double>(x.data(), x.data() + x.size()));
  s.x_prev(s.x());
  s.x_true(s.x());
  s.u_prev(std::vector<double>(u.data(), u.data() + u.size()));
  s.disturbance(std::vector<double>(u.size(), 0.0));
  const control::OutputVec y = cfg.scenario.reference_at(static_cast<int>(k));
  s.y_des(std::vector<double>(y.data(), y.data() + y.size()));
  const Eigen::VectorXd y0 = cfg.model->C() * x;
  s.y(std::vector<double>(y0.data(), y0.data() + y0.size()));
  return s;
}

// The built-in model (the quad-tilt-wing) and its message sizes.
inline const model::Model& qtw_model() {
  static const model::Model m =
      model::parse_model(std::string(control::builtin_model_text()), control::kBuiltinModelSource);
  return m;
}
inline constexpr tsmpc::dds::MessageSizes kQtwSizes{.states = 6, .inputs = 3, .outputs = 3, .premises = 2, .vertices = 4};

// Samples whose vectors hold the values of a model of sizes n (zeros; uniform weights): what a
// valid sample holds, for a test to set the fields it is about.
inline tsmpc::msg::PlantState zero_state(const tsmpc::dds::MessageSizes& n = kQtwSizes) {
  tsmpc::msg::PlantState s;
  for (auto* v : {&s.x(), &s.x_prev(), &s.x_true()}) v->assign(n.states, 0.0);
  for (auto* v : {&s.u_prev(), &s.disturbance()}) v->assign(n.inputs, 0.0);
  s.y_des().assign(n.outputs, 0.0);
  s.y().assign(n.outputs, 0.0);
  return s;
}
inline tsmpc::msg::Membership zero_membership(const tsmpc::dds::MessageSizes& n = kQtwSizes) {
  tsmpc::msg::Membership m;
  m.theta().assign(n.premises, 0.0);
  m.mu().assign(n.vertices, 1.0 / n.vertices);
  return m;
}
inline tsmpc::msg::LocalControl zero_local(const tsmpc::dds::MessageSizes& n = kQtwSizes) {
  tsmpc::msg::LocalControl l;
  l.region(1);
  l.u().assign(n.inputs, 0.0);
  l.du().assign(n.inputs, 0.0);
  return l;
}
inline tsmpc::msg::Command zero_command(const tsmpc::dds::MessageSizes& n = kQtwSizes) {
  tsmpc::msg::Command c;
  c.u().assign(n.inputs, 0.0);
  return c;
}

}  // namespace tsmpc::loop::test
