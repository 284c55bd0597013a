#include "loop/plant_model.hpp"

#include "loop/arrays.hpp"

namespace tsmpc::loop {

PlantModel::PlantModel(const control::SystemConfig& cfg, const std::string& run_id, Write write)
    : sc_((require_message_sizes(*cfg.model), cfg.scenario)),  // the messages' sizes first
      plant_(*cfg.model, cfg.plant, cfg.integrator, sc_.Ts, sc_.x0, sc_.u_prev0),
      u_prev_(sc_.u_prev0),
      write_(std::move(write)) {
  s_.run_id(run_id);
}

const tsmpc::msg::PlantState& PlantModel::state(uint32_t k) {
  s_.step(k);
  s_.t(k * sc_.Ts);
  const auto& p = plant_.sample();
  s_.x(to_arr<6>(p.x_meas));
  s_.x_prev(to_arr<6>(plant_.previous_measurement()));
  s_.u_prev(to_arr<3>(u_prev_));
  s_.y_des(to_arr<3>(sc_.reference_at(static_cast<int>(k))));
  s_.x_true(to_arr<6>(p.x_true));
  s_.disturbance(to_arr<3>(p.disturbance));
  return s_;
}

void PlantModel::apply(const control::InputVec& u) {
  plant_.advance(u);  // realtime: Ts == period, one tick of real time
  u_prev_ = u;
}

std::string new_run_id(std::time_t utc, long pid, unsigned nonce) {
  std::tm tm{};
  gmtime_r(&utc, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return std::string("run-") + buf + "-" + std::to_string(pid) + "-" + std::to_string(nonce);
}

}  // namespace tsmpc::loop
