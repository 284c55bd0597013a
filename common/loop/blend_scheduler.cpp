#include "loop/blend_scheduler.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

#include "deploy/topics.hpp"  // the topic names refusals name
#include "loop/arrays.hpp"

namespace tsmpc::loop {

namespace msg = tsmpc::msg;
using tsmpc::control::InputVec;

namespace {

constexpr const char* kMembership = tsmpc::deploy::topic::membership;
constexpr const char* kLocal = tsmpc::deploy::topic::local_control;

}  // namespace

BlendScheduler::Pending::Pending(int regions) : local(static_cast<std::size_t>(regions)) {
  reserve_largest(mem);
  for (auto& l : local) reserve_largest(l);
}

void BlendScheduler::Pending::clear() {
  has_mem = false;
  present = 0;
  deadline.reset();
}

BlendScheduler::BlendScheduler(BlendSettings settings, Reporter& reporter,
                               std::function<void(const msg::Command&)> publish)
    : s_(std::move(settings)),
      r_(reporter),
      publish_(std::move(publish)),
      used_(static_cast<std::size_t>(s_.regions)),
      u_prev_(s_.u0),
      u_local_(static_cast<std::size_t>(s_.regions), s_.u0) {
  if (s_.regions < 1 || s_.regions > model::kMaxVertices)
    throw std::invalid_argument("BlendSettings.regions " + std::to_string(s_.regions) + " is not in 1.." +
                                std::to_string(model::kMaxVertices));
  reserve_largest(command_);
  spare_.reserve(s_.window + 1);
  for (uint32_t k = 0; k <= s_.window; ++k) {
    pending_.emplace(k, Pending(s_.regions));
    spare_.push_back(pending_.extract(k));
  }
}

void BlendScheduler::release(std::map<uint32_t, Pending>::iterator first,
                             std::map<uint32_t, Pending>::iterator last) {
  while (first != last) {
    const auto next = std::next(first);
    if (spare_.size() < spare_.capacity())
      spare_.push_back(pending_.extract(first));
    else
      pending_.erase(first);
    first = next;
  }
}

// A sample for `step`: refused if its step is closed (lockstep) or too far ahead; late in
// realtime, where a step beyond the window moves the window (the blender follows the newest step).
bool BlendScheduler::admit(const char* topic, uint32_t step) {
  if (closed_ && step <= *closed_) {
    if (s_.realtime) {
      ++n_.late;
      if (worth_logging(n_.late))
        r_.log(Level::warn, "late " + std::string(topic) + " sample for step " + std::to_string(step) + " (step " +
                                std::to_string(*closed_) + " already closed) [" + std::to_string(n_.late) + " late]");
      r_.event(msg::RunEventKind::EVENT_LATE_SAMPLE, step, std::string(topic) + " arrived after the blend");
    } else {
      r_.refuse(topic, step, "step already blended (last " + std::to_string(*closed_) + ")");
    }
    return false;
  }
  const uint32_t base = closed_ ? *closed_ + 1 : 0;
  if (closed_ && step >= base + s_.window) {
    if (!s_.realtime) {
      r_.refuse(topic, step, "step too far ahead of " + std::to_string(base));
      return false;
    }
    ++n_.window_moves;
    drop_below(step - s_.window + 1, std::string(topic) + " of step " + std::to_string(step) +
                                         " is beyond the window of " + std::to_string(s_.window) + " steps");
  }
  return true;
}

BlendScheduler::Pending& BlendScheduler::open_step(uint32_t step, Clock::time_point now) {
  auto it = pending_.find(step);
  if (it == pending_.end()) {
    if (spare_.empty()) {
      it = pending_.emplace(step, Pending(s_.regions)).first;
    } else {
      auto node = std::move(spare_.back());
      spare_.pop_back();
      node.key() = step;
      node.mapped().clear();
      it = pending_.insert(std::move(node)).position;
    }
  }
  Pending& p = it->second;
  if (s_.realtime && !p.deadline) p.deadline = now + s_.budget;
  return p;
}

// Realtime: closes every open step below `base` without a command (counted, one event).
void BlendScheduler::drop_below(uint32_t base, const std::string& why) {
  const uint32_t from =
      closed_ ? *closed_ + 1 : (pending_.empty() ? base : std::min(base, pending_.begin()->first));
  if (base <= from) return;
  n_.dropped += base - from;
  ++n_.drops;
  release(pending_.begin(), pending_.lower_bound(base));
  closed_ = base - 1;
  const std::string range = std::to_string(from) + ".." + std::to_string(base - 1);
  if (worth_logging(n_.drops))
    r_.log(Level::warn,
           "steps " + range + " dropped without a command: " + why + " [" + std::to_string(n_.dropped) + " dropped]");
  r_.event(msg::RunEventKind::EVENT_LATE_SAMPLE, from, "steps " + range + " dropped: " + why);
}

void BlendScheduler::on_membership(const msg::Membership& m, Clock::time_point now) {
  if (!admit(kMembership, m.step())) return;
  auto& p = open_step(m.step(), now);
  if (p.has_mem) {
    r_.refuse(kMembership, m.step(), "duplicate memberships");
    return;
  }
  p.mem = m;  // into the node's storage: no allocation
  p.has_mem = true;
}

void BlendScheduler::on_local(const msg::LocalControl& l, Clock::time_point now) {
  if (!admit(kLocal, l.step())) return;
  Pending& p = open_step(l.step(), now);
  const int j = l.region() - 1;
  auto& slot = p.local[static_cast<std::size_t>(j)];
  if (!p.has_local(j)) {
    slot = l;
    p.present |= control::RegionMask{1} << j;
    return;
  }
  ++n_.superseded;  // the stronger one is used (the first on a tie)
  if (l.strength() > slot.strength()) {
    r_.log(Level::info, "step " + std::to_string(l.step()) + " region " + std::to_string(int(l.region())) + ": " +
                            l.controller_id().to_string() + " (strength " + std::to_string(l.strength()) +
                            ") supersedes " + slot.controller_id().to_string());
    slot = l;
  }
}

// u(k-1): u_j - du_j of the first local control present (u_j = u(k-1) + du_j, within an ulp),
// else the last command (the plant holds it too), else u0.
const InputVec& BlendScheduler::u_prev(const Pending& p) {
  for (int j = 0; j < s_.regions; ++j)
    if (p.has_local(j)) {
      const auto& l = p.local[static_cast<std::size_t>(j)];
      u_prev_ = to_vec<InputVec>(l.u()) - to_vec<InputVec>(l.du());
      return u_prev_;
    }
  return last_u_ ? *last_u_ : s_.u0;
}

const eprosima::fastrtps::fixed_string<64>& BlendScheduler::run_id(const Pending& p) {
  if (p.has_mem) return p.mem.run_id();
  for (std::size_t j = 0; j < p.local.size(); ++j)
    if (p.has_local(static_cast<int>(j))) return p.local[j].run_id();
  static const eprosima::fastrtps::fixed_string<64> none;  // not reached: a sample opens a step
  return none;
}

void BlendScheduler::publish(uint32_t step, Pending& p) {
  const InputVec u_prev = this->u_prev(p);
  for (int j = 0; j < s_.regions; ++j) {
    const auto& l = p.local[static_cast<std::size_t>(j)];
    u_local_[static_cast<std::size_t>(j)] = p.has_local(j) ? to_vec<InputVec>(l.u()) : u_prev;
  }
  for (int j = 0; j < s_.regions; ++j) {
    const auto& l = p.local[static_cast<std::size_t>(j)];
    auto& u = used_[static_cast<std::size_t>(j)];
    if (!p.has_local(j) || l.controller_id() == u.id) continue;
    u.previous = u.id.empty() ? "-" : u.id;
    u.id = l.controller_id().to_string();
    u.strength = l.strength();
    u.since = step;
    const std::string change = "region " + std::to_string(j + 1) + ": " + u.previous + " -> " + u.id +
                               " (strength " + std::to_string(u.strength) + ")";
    r_.log(Level::info, "step " + std::to_string(step) + ": " + change);
    msg::RunEvent e;
    e.kind(msg::RunEventKind::EVENT_CONTROLLER_CHANGE);
    e.step(step);
    e.region(static_cast<uint8_t>(j + 1));
    e.from_controller(u.previous);
    e.to_controller(u.id);
    e.strength(u.strength);
    e.text(change);
    r_.event(std::move(e));
  }
  msg::Command& c = command_;
  c.run_id(run_id(p));
  c.step(step);
  if (p.has_mem) {
    const auto b = tsmpc::control::blend(to_vec<control::Weights>(p.mem.mu()), u_local_, p.present, u_prev);
    to_msg(c.u(), b.u);
    c.regions_mask(b.regions_mask);
    c.degraded(b.degraded);
    last_u_ = b.u;
    if (b.held) ++n_.held;
  } else {  // no memberships: nothing to weigh with, hold u(k-1)
    to_msg(c.u(), u_prev);
    c.regions_mask(0);
    c.degraded(true);
    last_u_ = u_prev;
    ++n_.held;
  }
  publish_(c);
  ++n_.published;
  if (c.degraded()) {
    ++n_.degraded;
    std::string missing;
    if (!p.has_mem) missing += " memberships";
    for (int j = 0; j < s_.regions; ++j)
      if (!p.has_local(j)) missing += " region" + std::to_string(j + 1);
    if (worth_logging(n_.degraded))
      r_.log(Level::warn, "step " + std::to_string(step) + ": degraded command, missing:" + missing + " [" +
                              std::to_string(n_.degraded) + " degraded]");
    r_.event(msg::RunEventKind::EVENT_DEADLINE_MISS, step, "blend deadline: missing" + missing);
  }
  last_done_ = step;
  closed_ = step;
  release(pending_.begin(), pending_.upper_bound(step));
}

void BlendScheduler::blend_ready(Clock::time_point now) {
  while (!pending_.empty()) {
    auto it = pending_.begin();
    Pending& p = it->second;
    const bool expired = s_.realtime && p.deadline && now >= *p.deadline;
    const bool newer_step = s_.realtime && std::next(it) != pending_.end();
    if (!(p.complete(s_.regions) || expired || newer_step)) break;
    publish(it->first, p);
  }
}

std::optional<Clock::time_point> BlendScheduler::next_wake() const {
  std::optional<Clock::time_point> next;
  auto earliest = [&next](const std::optional<Clock::time_point>& t) {
    if (t && (!next || *t < *next)) next = t;
  };
  for (const auto& [k, p] : pending_) earliest(p.deadline);
  // Waiting for the recorder's release: its event wakes the caller; the timeout is ours.
  if (resend_at_) earliest(awaiting_release() ? std::max(*resend_at_, lost_at_ + s_.release_timeout) : *resend_at_);
  return next;
}

void BlendScheduler::on_writer_lost(const std::string& writer, Clock::time_point now) {
  if (s_.realtime) return;  // realtime blends degraded at the deadline instead
  unreleased_.insert(writer);
  lost_at_ = now;
  resend_at_ = now;
  resend_rounds_ = 0;
}

void BlendScheduler::on_released(bool recorder, const std::set<std::string>& released) {
  recorder_ = recorder;
  std::erase_if(unreleased_, [&](const std::string& w) { return released.count(w) > 0; });
}

std::vector<msg::AdminRequest> BlendScheduler::due_resends(Clock::time_point now) {
  std::vector<msg::AdminRequest> out;
  if (!resend_at_ || now < *resend_at_) return out;
  if (awaiting_release()) {
    if (now < lost_at_ + s_.release_timeout) return out;
    std::string writers;
    for (const auto& w : unreleased_) writers += " " + w;
    r_.log(Level::warn, "the recorder reported no release of the lost local-control writer(s)" + writers + " within " +
                            std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(s_.release_timeout).count()) +
                            " ms: resending anyway (the recorder may drop the answer)");
  }
  unreleased_.clear();  // one wait per loss: a release reported later changes nothing
  resend_at_.reset();
  const auto it = pending_.begin();
  if (it == pending_.end()) return out;
  for (int j = 0; j < s_.regions; ++j) {
    if (it->second.has_local(j)) continue;
    const std::string& lost = used_[static_cast<std::size_t>(j)].id;
    if (retiring_.count(lost)) continue;  // its successor answers
    msg::AdminRequest rq;
    rq.request_id(s_.request_prefix + "-" + std::to_string(++request_seq_));
    rq.kind(msg::AdminKind::ADMIN_RESEND);
    rq.region(static_cast<uint8_t>(j + 1));
    rq.sender("blender");
    rq.step(it->first);
    out.push_back(rq);
    ++n_.resend_requests;
    r_.log(Level::warn, "step " + std::to_string(it->first) + ": region " + std::to_string(j + 1) +
                            " lost its controller " + lost + "; asking its standby to answer again");
  }
  if (!out.empty() && ++resend_rounds_ < s_.max_resend_rounds) resend_at_ = now + s_.resend_interval;
  return out;
}

std::vector<msg::AdminReply> BlendScheduler::owners(const msg::AdminRequest& status) const {
  std::vector<msg::AdminReply> out;
  if (status.kind() != msg::AdminKind::ADMIN_STATUS) return out;
  for (int j = 0; j < s_.regions; ++j) {
    if (status.region() != 0 && status.region() != j + 1) continue;
    const auto& u = used_[static_cast<std::size_t>(j)];
    msg::AdminReply r;
    r.request_id(status.request_id());
    r.kind(msg::AdminKind::ADMIN_OWNER);
    r.region(static_cast<uint8_t>(j + 1));
    r.controller_id(u.id);
    r.source("blender");
    r.role("blender");
    r.strength(u.strength);
    r.answered(last_done_.has_value());
    r.last_step(last_done_.value_or(0));
    r.step(u.since);
    r.peer(u.previous);
    out.push_back(r);
  }
  return out;
}

}  // namespace tsmpc::loop
