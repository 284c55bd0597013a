#include "loop/worker_mpc.hpp"

#include "loop/arrays.hpp"

namespace tsmpc::loop {

namespace msg = tsmpc::msg;

WorkerMpc::WorkerMpc(control::LocalMpc& mpc, uint8_t region, const std::string& controller_id, int32_t strength)
    : mpc_(mpc) {
  m_.region(region);
  m_.controller_id(controller_id);
  m_.strength(strength);
}

const msg::LocalControl& WorkerMpc::answer(const msg::PlantState& s, Reporter& rep) {
  const control::MpcInput in{to_vec<6>(s.x()), to_vec<6>(s.x_prev()), to_vec<3>(s.u_prev()), to_vec<3>(s.y_des())};
  const control::UpdateStatus st = mpc_.update(in, lc_);
  if (st != control::UpdateStatus::Ok) {
    ++failed_;
    rep.event(msg::RunEventKind::EVENT_FAULT, s.step(),
              std::string("local MPC: ") + control::to_string(st) + " (" + qp::to_string(lc_.qp_status) +
                  "), holding u(k-1)");
  }
  m_.run_id(s.run_id());
  m_.step(s.step());
  m_.u(to_arr<3>(lc_.u));
  m_.du(to_arr<3>(lc_.du));
  m_.qp_status(static_cast<int32_t>(lc_.qp_status));
  m_.iterations(static_cast<uint32_t>(lc_.iterations));
  m_.solve_us(lc_.solve_us);
  ++answered_;
  return m_;
}

}  // namespace tsmpc::loop
