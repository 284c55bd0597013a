#include "loop/plant_model.hpp"

#include "loop/arrays.hpp"

namespace tsmpc::loop {

PlantModel::PlantModel(const control::SystemConfig& cfg, const std::string& run_id, Write write)
    : sc_(cfg.scenario),
      plant_(*cfg.model, cfg.plant, cfg.integrator, sc_.Ts, sc_.x0, sc_.u_prev0),
      C_(cfg.model->C()),
      y_(cfg.model->ny()),
      u_prev_(sc_.u_prev0),
      write_(std::move(write)) {
  s_.run_id(run_id);
  reserve_largest(s_);  // state() never allocates
}

const tsmpc::msg::PlantState& PlantModel::state(uint32_t k) {
  s_.step(k);
  s_.t(k * sc_.Ts);
  const auto& p = plant_.sample();
  to_msg(s_.x(), p.x_meas);
  to_msg(s_.x_prev(), plant_.previous_measurement());
  to_msg(s_.u_prev(), u_prev_);
  to_msg(s_.y_des(), sc_.reference_at(static_cast<int>(k)));
  to_msg(s_.x_true(), p.x_true);
  outputs_of(C_, p.x_meas, y_);
  to_msg(s_.y(), y_);
  to_msg(s_.disturbance(), p.disturbance);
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
