#include "loop/handover.hpp"

#include <algorithm>
#include <charconv>

#include "loop/arrays.hpp"

namespace tsmpc::loop {

namespace msg = tsmpc::msg;

namespace {

std::string step_or_none(const std::optional<uint32_t>& s) { return s ? std::to_string(*s) : std::string("none"); }

}  // namespace

Handover::Handover(Config cfg, Outputs out, Reporter& rep)
    : cfg_(std::move(cfg)),
      id_(cfg_.controller.controller_id().to_string()),
      region_(std::to_string(cfg_.controller.region())),
      out_(std::move(out)),
      rep_(rep),
      role_(cfg_.takeover ? Role::joining : Role::active),
      held_(cfg_.keep, [](msg::PlantState& s) { reserve_largest(s); }),
      answers_(cfg_.keep, [](msg::LocalControl& l) { reserve_largest(l); }) {
  reserve_largest(newest_);
}

std::string Handover::role_name() const {
  if (role_ == Role::joining) return "joining";
  if (role_ == Role::retiring) return "retiring";
  if (owner_ == id_) return "active";
  return owner_.empty() ? "ready" : "standby";
}

std::optional<Clock::time_point> Handover::deadline() const {
  if (role_ == Role::joining) return join_deadline_;
  return std::nullopt;
}

void Handover::state(const msg::PlantState& s) {
  last_seen_ = s.step();
  if (!cfg_.realtime) {
    handle(s);
    return;
  }
  if (has_newest_) ++skipped_;
  newest_ = s;
  has_newest_ = true;
}

bool Handover::end_of_batch(Clock::time_point now) {
  if (has_newest_) {
    if (!retired_) handle(newest_);
    has_newest_ = false;
  }
  bool wake = retired_;
  if (role_ == Role::joining && !join_deadline_ && !held_.empty()) {
    const uint32_t first_held = held_.front().step();
    msg::AdminRequest rq;
    rq.request_id(id_ + "-handover");
    rq.kind(msg::AdminKind::ADMIN_HANDOVER);
    rq.region(cfg_.controller.region());
    rq.sender(id_);
    rq.strength(cfg_.controller.strength());
    rq.step(first_held);
    out_.request(rq);
    join_deadline_ = now + std::chrono::duration_cast<Clock::duration>(
                               std::chrono::duration<double>(cfg_.takeover_timeout_s));
    rep_.log(Level::info, "asked region " + region_ + "'s owner for a step boundary (strength " +
                              std::to_string(cfg_.controller.strength()) + ", holding states from step " +
                              std::to_string(first_held) + ")");
    wake = true;
  }
  return wake;
}

// One state this worker may act on: answer it, hold it (joining), or retire on the successor's
// first step.
void Handover::handle(const msg::PlantState& s) {
  if (role_ == Role::joining) {
    held_.push_back(s);
    return;
  }
  if (answer_from_ && s.step() < *answer_from_) return;  // the old owner's step
  if (retire_at_ && s.step() >= *retire_at_) {
    retired_ = true;
    return;
  }
  answers_.push_back(out_.answer(s));
  last_answered_ = s.step();
}

void Handover::become_active(uint32_t from, const std::string& why) {
  role_ = Role::active;
  answer_from_ = from;
  rep_.log(Level::info, "region " + region_ + ": answering from step " + std::to_string(from) + " (" + why + ")");
  // Active now: handle() answers (or skips) each held state and holds no more.
  for (std::size_t i = 0; i < held_.size(); ++i) handle(held_[i]);
  held_.clear();
}

void Handover::reply(const msg::AdminReply& r) {
  if (r.kind() != msg::AdminKind::ADMIN_GRANT || r.peer() != id_ || role_ != Role::joining) return;
  become_active(r.step(), "granted by " + r.controller_id().to_string());
}

void Handover::tick(Clock::time_point now) {
  if (role_ != Role::joining || !join_deadline_ || now < *join_deadline_) return;
  // No grant: answer from the newest state held (or the next one).
  const uint32_t from = held_.empty() ? (last_seen_ ? *last_seen_ + 1 : 0) : held_.back().step();
  rep_.log(Level::warn, "region " + region_ + ": no grant within " + number(cfg_.takeover_timeout_s) +
                            " s (no live owner?): taking over alone from step " + std::to_string(from));
  become_active(from, "no grant");
}

void Handover::event(const msg::RunEvent& e) {
  if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && cfg_.exit_on_stop) done_ = true;
  if (e.kind() == msg::RunEventKind::EVENT_CONTROLLER_CHANGE && e.source() == "blender" &&
      e.region() == cfg_.controller.region())
    owner_ = e.to_controller().to_string();
}

void Handover::request(const msg::AdminRequest& rq) {
  // Request ids make every request act once, however often it is delivered.
  if (!handled_.insert(rq.request_id().to_string()).second) return;
  if (rq.region() != 0 && rq.region() != cfg_.controller.region()) return;
  if (rq.target().size() != 0 && rq.target() != id_) return;
  if (rq.sender() == id_) return;
  const int32_t strength = cfg_.controller.strength();
  switch (rq.kind()) {
    case msg::AdminKind::ADMIN_STATUS:
      send_reply(msg::AdminKind::ADMIN_STATUS, rq.request_id().to_string());
      break;
    case msg::AdminKind::ADMIN_HANDOVER: {
      // Only the region's owner grants (a standby never does); before the run nobody answered
      // and the first worker asked grants from step 0.
      const bool is_owner = owner_ == id_ || (owner_.empty() && !last_answered_);
      if (role_ != Role::active || !is_owner || rq.strength() <= strength) {
        rep_.log(Level::info, "handover request from " + rq.sender().to_string() + " (strength " +
                                  std::to_string(rq.strength()) + ") ignored: " + role_name() + " " + id_ +
                                  " strength " + std::to_string(strength));
        break;
      }
      // One more step of margin (realtime); never before the first state the joiner holds.
      retire_at_ = std::max<uint32_t>(last_answered_ ? *last_answered_ + 2 : 0, rq.step());
      successor_ = rq.sender().to_string();
      role_ = Role::retiring;
      rep_.log(Level::info, "region " + region_ + ": handing over to " + successor_ + " from step " +
                                std::to_string(*retire_at_) + " (last answered " + step_or_none(last_answered_) + ")");
      send_reply(msg::AdminKind::ADMIN_GRANT, rq.request_id().to_string());
      if (last_seen_ && *last_seen_ >= *retire_at_) retired_ = true;
      break;
    }
    case msg::AdminKind::ADMIN_RETIRE:
      if (rq.target() != id_) break;  // never retire on a broadcast
      rep_.log(Level::info, "retire requested by " + rq.sender().to_string());
      retire_at_ = last_answered_ ? *last_answered_ + 1 : 0;
      role_ = Role::retiring;
      retired_ = true;
      break;
    case msg::AdminKind::ADMIN_RESEND:
      if (owner_ == id_) break;  // the owner's sample was delivered already
      for (std::size_t i = 0; i < answers_.size(); ++i)
        if (const auto& a = answers_[i]; a.step() == rq.step()) {
          out_.write_again(a);
          ++resent_;
          rep_.log(Level::info, "region " + region_ + ": step " + std::to_string(rq.step()) +
                                    " written again (blender's request " + rq.request_id().to_string() + ")");
        }
      break;
    default:
      break;
  }
}

void Handover::send_retired() {
  role_ = Role::retiring;
  send_reply(msg::AdminKind::ADMIN_RETIRED, "");
  rep_.log(Level::info, "region " + region_ + ": retired after step " + step_or_none(last_answered_) +
                            (successor_.empty() ? std::string() : ", successor " + successor_));
}

void Handover::send_reply(msg::AdminKind kind, const std::string& request_id) {
  const msg::ControllerConfig& cc = cfg_.controller;
  msg::AdminReply r;
  r.region(cc.region());
  r.controller_id(cc.controller_id());
  r.source(cfg_.source);
  r.strength(cc.strength());
  r.method(cc.method());
  r.nc(cc.nc());
  r.np(cc.np());
  r.lambda(cc.lambda());
  r.text(cc.tuning_file());
  r.request_id(request_id);
  r.kind(kind);
  r.role(role_name());
  r.answered(last_answered_.has_value());
  r.last_step(last_answered_.value_or(0));
  r.step(retire_at_.value_or(answer_from_.value_or(0)));
  r.peer(successor_);
  out_.reply(r);
}

}  // namespace tsmpc::loop
