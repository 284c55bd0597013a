#pragma once
// The mpc-worker's decisions (live swap and hot standby, docs/operations.md): which plant states
// it answers, the handover of a region between two workers, retiring, and the answers to admin
// requests. The worker's MPC and writers sit behind Outputs; time is passed in.
//
// - A worker answers every state it may answer; EXCLUSIVE ownership of the region's LocalControl
//   instance makes readers deliver only the strongest live writer's samples.
// - A joiner (takeover) answers nothing before the owner's GRANT{step s}, then every step >= s;
//   the owner answers every step < s, then retires. The sets of steps are disjoint, so no step is
//   missing or answered twice, in lockstep and in realtime.
// - The joiner asks only once it holds a state k0: a VOLATILE state written before the plant's
//   writer matched the joiner's reader never arrives, while holding k0 proves every later one
//   does. The owner therefore grants s = max(its last answer + 2, k0).
// - A standby answers every step too and, on the blender's RESEND (the owner died while the
//   blender waited for step k), writes its kept answer to k again; readers accept it now that
//   the dead owner lost the instance.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <set>
#include <string>

#include "loop/reporter.hpp"
#include "loop/ring.hpp"

namespace tsmpc::loop {

// Per-step path (docs/architecture.md): state and end_of_batch (the receive thread); they
// allocate nothing for an active worker (tests/loop/test_no_allocation.cpp). Everything else is
// the control plane: per-step path: no.
class Handover {
 public:
  // The worker's side effects (its MPC and writers; every write is checked there).
  struct Outputs {
    // Solves state s and writes the answer; returns the sample written (kept for RESEND).
    std::function<const tsmpc::msg::LocalControl&(const tsmpc::msg::PlantState&)> answer;
    std::function<void(const tsmpc::msg::LocalControl&)> write_again;  // RESEND
    std::function<void(const tsmpc::msg::AdminRequest&)> request;
    std::function<void(const tsmpc::msg::AdminReply&)> reply;
  };
  struct Config {
    // The worker's announced configuration (region, id, strength, tuning): every reply carries it.
    tsmpc::msg::ControllerConfig controller;
    std::string source;     // the service instance, e.g. "mpc-worker-2"
    bool realtime = false;  // only the newest state of a batch is answered
    bool takeover = false;  // start by joining a running loop
    double takeover_timeout_s = 5.0;
    bool exit_on_stop = false;  // the plant's stop event ends the worker
    std::size_t keep = 64;      // answers kept for RESEND, states held while joining
  };
  enum class Role { active, joining, retiring };

  // Not thread-safe: the worker calls it from two threads under one lock. Per-step path: no.
  Handover(Config cfg, Outputs out, Reporter& rep);

  // Receive thread: each state accepted in step order, then end_of_batch(). Lockstep handles
  // each at once; realtime only the newest of the batch (an older one's period is over and the
  // blender closed it; answering a backlog only deepens it), the others are counted as skipped.
  // Per-step path: yes.
  void state(const tsmpc::msg::PlantState& s);
  // True when the control thread must look again (the request was sent, or the worker retired).
  // Per-step path: yes (a joiner's first request is logged, once).
  bool end_of_batch(Clock::time_point now);

  // Control thread, in this order: grants first (the held states are then answered, or not, by
  // the new role), the join timeout, run events, admin requests. Per-step path: no.
  void reply(const tsmpc::msg::AdminReply& r);
  void tick(Clock::time_point now);
  // Only events whose writer speaks for their source (admission.hpp); the worker checks that.
  void event(const tsmpc::msg::RunEvent& e);
  void request(const tsmpc::msg::AdminRequest& rq);
  // After the worker stopped answering: the final RETIRED reply.
  void send_retired();

  // Set while joining once the request went out: take over alone when it passes.
  // Per-step path: no (this and the accessors below: the control thread and the stop summary).
  std::optional<Clock::time_point> deadline() const;
  bool retired() const { return retired_; }
  bool finished() const { return done_ || retired_; }
  Role role() const { return role_; }
  std::string role_name() const;
  const std::string& owner() const { return owner_; }
  std::optional<uint32_t> last_answered() const { return last_answered_; }
  std::optional<uint32_t> answer_from() const { return answer_from_; }
  std::optional<uint32_t> retire_at() const { return retire_at_; }
  std::size_t held() const { return held_.size(); }
  uint64_t resent() const { return resent_; }
  uint64_t skipped() const { return skipped_; }

 private:
  void handle(const tsmpc::msg::PlantState& s);
  void become_active(uint32_t from, const std::string& why);
  void send_reply(tsmpc::msg::AdminKind kind, const std::string& request_id);

  Config cfg_;
  const std::string id_;      // this worker's controller id
  const std::string region_;  // for the log lines
  Outputs out_;
  Reporter& rep_;
  Role role_;
  std::optional<uint32_t> answer_from_;    // first step this worker may answer (granted)
  std::optional<uint32_t> retire_at_;      // the successor's first step: answer every step before
  std::optional<uint32_t> last_answered_;
  std::optional<uint32_t> last_seen_;      // the newest state accepted
  std::string owner_;                      // the controller the blender uses for this region
  std::string successor_;
  Ring<tsmpc::msg::PlantState> held_;       // joining: the last `keep` states seen before the grant
  Ring<tsmpc::msg::LocalControl> answers_;  // the last `keep` answers, for RESEND
  tsmpc::msg::PlantState newest_;                 // realtime: the batch's newest state, if has_newest_
  bool has_newest_ = false;
  std::set<std::string> handled_;                 // admin request ids already handled
  std::optional<Clock::time_point> join_deadline_;
  bool done_ = false, retired_ = false;
  uint64_t resent_ = 0, skipped_ = 0;
};

}  // namespace tsmpc::loop
