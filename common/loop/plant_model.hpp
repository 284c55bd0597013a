#pragma once
// The simulated plant over a run: x(k), x(k-1) and u(k-1) as the controllers read them (x as
// measured), its outputs y(k) = C x(k) for viewers, with the true x(k) and the disturbance for the recorder, advanced by the core's
// control::SimulatedPlant one Ts at a time. tsmpc::loop::StepClock decides what is applied when.
#include <cstdint>
#include <ctime>
#include <functional>
#include <string>

#include "control/config.hpp"
#include "control/simulated_plant.hpp"
#include "loop/step_clock.hpp"

namespace tsmpc::loop {

class PlantModel final : public StepClock::Plant {
 public:
  using Write = std::function<void(const tsmpc::msg::PlantState&)>;
  // Not real-time (creates the integrator). cfg must outlive the model; write publishes a state.
  // Per-step path: no.
  PlantModel(const control::SystemConfig& cfg, const std::string& run_id, Write write);
  // State k of the run (t = k Ts, the reference y_des(k)). Per-step path: yes, as publish and
  // apply; the three allocate nothing (tests/loop/test_no_allocation.cpp).
  const tsmpc::msg::PlantState& state(uint32_t k);
  void publish(uint32_t k) override { write_(state(k)); }
  // Integrates one Ts with u held; u becomes u(k-1) of the next state.
  void apply(const control::InputVec& u) override;
  const control::StateVec& x() const { return plant_.sample().x_true; }  ///< the true x(k); per-step path: no

 private:
  const control::Scenario& sc_;
  control::SimulatedPlant plant_;
  Eigen::MatrixXd C_;  // y = C x of the measured state
  control::OutputVec y_;
  control::InputVec u_prev_;
  tsmpc::msg::PlantState s_;
  Write write_;
};

// A new run's id: "run-<UTC time>-<pid>-<nonce>" (unique across hosts and restarts in practice).
// Per-step path: no.
std::string new_run_id(std::time_t utc, long pid, unsigned nonce);

}  // namespace tsmpc::loop
