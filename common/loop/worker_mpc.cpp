#include "loop/worker_mpc.hpp"

#include "control/method_class.hpp"

#include "loop/arrays.hpp"

namespace tsmpc::loop {

namespace msg = tsmpc::msg;

WorkerMpc::WorkerMpc(control::LocalMpc& mpc, uint8_t region, const std::string& controller_id, int32_t strength)
    : mpc_(mpc) {
  m_.region(region);
  m_.controller_id(controller_id);
  m_.strength(strength);
  reserve_largest(m_);  // answer() never allocates
}

const msg::LocalControl& WorkerMpc::answer(const msg::PlantState& s, Reporter& rep) {
  using namespace tsmpc::control;
  const MpcInput in{to_vec<StateVec>(s.x()), to_vec<StateVec>(s.x_prev()), to_vec<InputVec>(s.u_prev()),
                    to_vec<OutputVec>(s.y_des())};
  const control::UpdateStatus st = mpc_.update(in, lc_);
  if (st != control::UpdateStatus::Ok) {
    ++failed_;
    rep.event(msg::RunEventKind::EVENT_FAULT, s.step(),
              std::string("local MPC: ") + control::to_string(st) + " (" + qp::to_string(lc_.qp_status) +
                  "), holding u(k-1)");
  }
  m_.run_id(s.run_id());
  m_.step(s.step());
  to_msg(m_.u(), lc_.u);
  to_msg(m_.du(), lc_.du);
  m_.qp_status(static_cast<int32_t>(lc_.qp_status));
  m_.iterations(static_cast<uint32_t>(lc_.iterations));
  m_.solve_us(lc_.solve_us);
  ++answered_;
  return m_;
}

msg::ControllerConfig controller_config(const control::SystemConfig& cfg, int region, const std::string& controller_id,
                                        int32_t strength, const std::string& tuning_file) {
  const control::RegionTuning& t = cfg.tuning.regions[static_cast<std::size_t>(region - 1)];
  const std::string& m = cfg.tuning.method;
  msg::ControllerConfig cc;
  cc.region(static_cast<uint8_t>(region));
  cc.controller_id(controller_id);
  const std::string cls = control::method_class(m);
  cc.method(cls == "analytical" ? msg::Method::METHOD_ANALYTICAL
            : cls == "manual"   ? msg::Method::METHOD_MANUAL
                                : msg::Method::METHOD_METAHEURISTIC);
  cc.nc(static_cast<uint16_t>(t.nc));
  cc.np(static_cast<uint16_t>(t.np));
  cc.ts(cfg.scenario.Ts);
  cc.lambda(std::vector<double>(t.lambda.data(), t.lambda.data() + t.lambda.size()));
  cc.strength(strength);
  cc.tuning_file(tuning_file);
  return cc;
}

}  // namespace tsmpc::loop
