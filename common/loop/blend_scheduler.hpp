#pragma once
// The blender's decisions, without DDS: which step to blend when, with which samples, and what
// to do when samples are missing, late or superseded.
//
// Step window: samples of steps after the last closed one are buffered per step (Pending); the
// first sample of a step opens it. The blender reads no plant state: u(k-1), which stands in for
// a missing region and is held when nothing can be blended, is u_j(k) - du_j(k) of any local
// control of step k (the workers' u_j = u(k-1) + du_j), else the last command published (what
// the plant itself holds), else u0. That is one delivery per step fewer (docs/performance.md).
// Lockstep blends a step when its memberships and every region's local control are in, in step
// order, and never drops one. Realtime blends at the deadline (budget after the step's first
// sample arrived), or at once when a sample of a newer step arrives (its state was published, so
// this step's period is over), over the regions that answered (renormalised, degraded), or holds
// u(k-1) when none did. A sample beyond the window moves the window so that the newest step is
// inside it; the steps it leaves behind are dropped, counted and reported (late_sample events).
//
// Controllers: per region and step exactly one local control is used; of two for one step (an
// ownership change between them, or a standby writing again) the stronger is kept. A change of
// the controller used for a region is reported at its step as a typed controller_change event.
// Lockstep resend: when a LocalControl writer is lost while the oldest step waits for its
// region, that region's other workers are asked to write the step again (AdminRequest RESEND),
// every resend_interval, up to max_resend_rounds rounds; a controller that handed over or retired
// is not asked for (its successor answers). Every EXCLUSIVE reader drops the standby's repeated
// answer until its own history has released the dead owner, so when the recorder runs the first
// round waits until the recorder reported releasing each writer the blender lost (its
// writer_lost events), at most release_timeout.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "control/blend.hpp"
#include "loop/reporter.hpp"

namespace tsmpc::loop {

struct BlendSettings {
  bool realtime = false;                  ///< false: lockstep (waits for everything, never drops)
  Clock::duration budget{};               ///< realtime: blend this long after step k's first sample arrived
  int regions = 0;                        ///< the model's vertices: regions 1..regions (validated samples)
  control::InputVec u0;                   ///< u(-1): held before the first command (the scenario's u_prev0; the model's inputs)
  uint32_t window = 64;                   ///< steps ahead of the last closed one that are buffered
  Clock::duration resend_interval = std::chrono::milliseconds(200);  ///< lockstep: between resend rounds
  /// lockstep: the longest wait for the recorder's release of a lost writer before the first
  /// round (then it resends anyway, warned: the recorder may drop that answer).
  Clock::duration release_timeout = std::chrono::seconds(2);
  int max_resend_rounds = 50;             ///< lockstep: resend rounds after a lost writer
  std::string request_prefix = "blender";  ///< AdminRequest ids: "<prefix>-<n>" (unique per process)
};

struct BlendCounters {
  uint64_t published = 0;   ///< commands produced
  uint64_t degraded = 0;    ///< of which degraded (a region or the memberships missing)
  uint64_t held = 0;        ///< of which held u(k-1) (nothing to blend)
  uint64_t late = 0;        ///< realtime: samples of a step already closed
  uint64_t dropped = 0;     ///< realtime: steps closed without a command
  uint64_t window_moves = 0;  ///< realtime: samples beyond the window that moved it
  uint64_t drops = 0;       ///< realtime: drop decisions (each closes one or more steps)
  uint64_t superseded = 0;  ///< second local controls of a (step, region)
  uint64_t resend_requests = 0;  ///< lockstep: RESEND requests asked for
};

// The controller a region's local controls came from at the last blended step.
struct UsedController {
  std::string id;        ///< empty before the region's first blended step
  std::string previous;  ///< "-" for the first
  int32_t strength = 0;
  uint32_t since = 0;    ///< the step it was first used at
};


// Per-step path (docs/architecture.md): on_membership, on_local, blend_ready, next_wake; they
// allocate nothing on the on-time path (tests/loop/test_no_allocation.cpp). A refusal, a late
// sample, a degraded or held command and a controller change are reported, which allocates.
class BlendScheduler {
 public:
  // `publish` receives every command, in step order; it must not call back into the scheduler.
  // Per-step path: no (makes the step window's nodes).
  BlendScheduler(BlendSettings settings, Reporter& reporter, std::function<void(const tsmpc::msg::Command&)> publish);

  // Samples already validated (tdds::invalid) and admitted (their writer is the expected one).
  // Each is refused, counted late or taken. Per-step path: yes.
  void on_membership(const tsmpc::msg::Membership& m, Clock::time_point now);
  void on_local(const tsmpc::msg::LocalControl& l, Clock::time_point now);

  // Blends, in step order, every step that is due: complete; realtime also an expired deadline or
  // a newer step opened. Per-step path: yes.
  void blend_ready(Clock::time_point now);

  // When blend_ready or due_resends next has something to do without a new sample (realtime
  // deadlines and stale steps, the lockstep resend timer); nullopt: only a sample can change it.
  // Per-step path: yes.
  std::optional<Clock::time_point> next_wake() const;

  // Lockstep: the LocalControl writer `writer` (its GUID) was lost; the resend rounds start once
  // the recorder released it (or at once without a recorder). Per-step path: no (this and the
  // rest of the class: the control plane).
  void on_writer_lost(const std::string& writer, Clock::time_point now);
  // Whether a recorder runs (its READY came), and the writers it reported releasing so far.
  void on_released(bool recorder, const std::set<std::string>& released);
  // A controller handed over or retired: its loss is not a failure, its successor answers.
  void on_retiring(const std::string& controller_id) { retiring_.insert(controller_id); }
  // The RESEND requests due now (each counted and logged): one per region without a local
  // control of the oldest open step; the next round is scheduled if any was due.
  std::vector<tsmpc::msg::AdminRequest> due_resends(Clock::time_point now);
  // The answer to an ADMIN_STATUS request: one ADMIN_OWNER reply per region it asks about.
  std::vector<tsmpc::msg::AdminReply> owners(const tsmpc::msg::AdminRequest& status) const;

  // Per-step path: no.
  const std::vector<UsedController>& used() const { return used_; }  ///< region j + 1 at j
  std::optional<uint32_t> last_blended() const { return last_done_; }
  const BlendCounters& counters() const { return n_; }
  std::size_t open_steps() const { return pending_.size(); }

 private:
  // One open step. Its samples' storage is made once (for the largest model) and kept when the
  // step closes and its node is reused: `has_mem` and `present` say what this step holds.
  struct Pending {
    explicit Pending(int regions);
    void clear();
    tsmpc::msg::Membership mem;
    bool has_mem = false;
    std::vector<tsmpc::msg::LocalControl> local;  // region j + 1 at j; valid where `present` has bit j
    control::RegionMask present = 0;
    std::optional<Clock::time_point> deadline;  // realtime: blend by then
    bool has_local(int j) const { return (present >> j) & 1u; }
    bool complete(int regions) const { return has_mem && present == control::all_regions(regions); }
  };

  bool admit(const char* topic, uint32_t step);
  Pending& open_step(uint32_t step, Clock::time_point now);
  void drop_below(uint32_t base, const std::string& why);
  void publish(uint32_t step, Pending& p);
  const control::InputVec& u_prev(const Pending& p);
  // The run id of the step's first membership or local control (no copy: per step, on the hot path).
  static const eprosima::fastrtps::fixed_string<64>& run_id(const Pending& p);

  BlendSettings s_;
  Reporter& r_;
  std::function<void(const tsmpc::msg::Command&)> publish_;
  // Closes the open steps in [first, last); their nodes go back to spare_.
  void release(std::map<uint32_t, Pending>::iterator first, std::map<uint32_t, Pending>::iterator last);

  std::map<uint32_t, Pending> pending_;
  // Nodes of closed steps, reused for the next ones: the step window allocates nothing after
  // construction (window + 1 nodes are made there).
  std::vector<std::map<uint32_t, Pending>::node_type> spare_;
  std::optional<uint32_t> last_done_;  // last blended step
  std::optional<uint32_t> closed_;     // last closed step: blended, or (realtime) dropped
  std::optional<control::InputVec> last_u_;  // the last command published
  std::vector<UsedController> used_;        // region j + 1 at j
  control::InputVec u_prev_;                // publish()'s scratch, so it allocates nothing
  std::vector<control::InputVec> u_local_;
  tsmpc::msg::Command command_;
  std::set<std::string> retiring_;
  std::optional<Clock::time_point> resend_at_;  // the next resend round
  std::set<std::string> unreleased_;  // writers lost here that the recorder has not released yet
  bool recorder_ = false;
  Clock::time_point lost_at_{};
  bool awaiting_release() const { return recorder_ && !unreleased_.empty(); }
  int resend_rounds_ = 0;
  uint64_t request_seq_ = 0;
  BlendCounters n_;
};

}  // namespace tsmpc::loop
