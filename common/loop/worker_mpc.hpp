#pragma once
// One region's local MPC as the mpc-worker runs it: a plant state in, the LocalControl sample
// out. A pure function of the state apart from the QP warm start, which does not change the
// solution.
#include <cstdint>
#include <string>

#include "control/config.hpp"
#include "control/mpc.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::loop {

class WorkerMpc {
 public:
  // mpc is activated by the caller (not real-time). Per-step path: no.
  WorkerMpc(control::LocalMpc& mpc, uint8_t region, const std::string& controller_id, int32_t strength);
  // Solves state s. A failed solve is a fault event, and the sample holds u(k-1).
  // Per-step path: yes; allocates nothing but a fault's report (tests/loop/test_no_allocation.cpp).
  const tsmpc::msg::LocalControl& answer(const tsmpc::msg::PlantState& s, Reporter& rep);
  // Per-step path: no (the stop summary).
  uint64_t answered() const { return answered_; }
  uint64_t failed() const { return failed_; }  // answers that hold u(k-1)

 private:
  control::LocalMpc& mpc_;
  control::LocalControl lc_;
  tsmpc::msg::LocalControl m_;
  uint64_t answered_ = 0, failed_ = 0;
};

// What a worker announces (durable ControllerConfig: the recorder and late joiners read it, and
// its admin replies carry the same): the region's tuning in cfg, the ownership strength, the file
// the tuning came from. Per-step path: no.
tsmpc::msg::ControllerConfig controller_config(const control::SystemConfig& cfg, int region,
                                               const std::string& controller_id, int32_t strength,
                                               const std::string& tuning_file);

}  // namespace tsmpc::loop
