#include "loop/step_clock.hpp"

#include <charconv>

#include "loop/arrays.hpp"

namespace tsmpc::loop {

namespace msg = tsmpc::msg;

StepClock::StepClock(Config cfg, Plant& plant, Reporter& rep)
    : cfg_(std::move(cfg)), plant_(plant), rep_(rep), u_latest_(cfg_.u0) {}

void StepClock::start(Clock::time_point now) {
  start_ = now;
  last_progress_ = now;
  if (!cfg_.realtime) plant_.publish(k_);
}

void StepClock::command(const msg::Command& c, const std::optional<std::string>& invalid) {
  if (invalid) {
    refuse(c.step(), *invalid);
    return;
  }
  if (c.run_id() != cfg_.run_id) {
    refuse(c.step(), "run id '" + c.run_id().to_string() + "' is not " + cfg_.run_id);
    return;
  }
  if (c.step() != k_) {
    if (cfg_.realtime && c.step() < k_) {
      // Late: its period is over. Counted; applied never, or (held_if_newer) held from now on
      // if newer than what the plant holds.
      ++n_.late;
      rep_.event(msg::RunEventKind::EVENT_LATE_SAMPLE, c.step(), "command arrived after its period");
      if (cfg_.late == LateCommand::held_if_newer && (!latest_step_ || c.step() > *latest_step_)) {
        latest_step_ = c.step();
        u_latest_ = to_vec<control::InputVec>(c.u());
      }
    } else {
      refuse(c.step(), "step " + std::to_string(c.step()) + " != expected " + std::to_string(k_));
    }
    return;
  }
  if (u_k_) {
    refuse(c.step(), "duplicate command");
    return;
  }
  if (c.degraded()) ++n_.degraded;
  u_k_ = to_vec<control::InputVec>(c.u());
}

bool StepClock::lockstep_step(Clock::time_point now) {
  // u(k) counts for the delivery it came in: one taken after the end or a fault is dropped.
  const std::optional<control::InputVec> u = u_k_;
  u_k_.reset();
  if (!u || !running()) return false;
  ++n_.on_time;
  plant_.apply(*u);
  ++k_;
  last_progress_ = now;
  if (k_ < cfg_.steps) {
    plant_.publish(k_);
    return false;
  }
  return true;
}

std::optional<Clock::time_point> StepClock::lockstep_due(Clock::time_point now) {
  if (!running()) return std::nullopt;
  const auto due = last_progress_ + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(cfg_.step_timeout_s));
  if (now < due) return due;
  rep_.log(Level::error, "step " + std::to_string(k_) + ": no command within " + number(cfg_.step_timeout_s) + " s");
  rep_.event(msg::RunEventKind::EVENT_FAULT, k_, "no command within the step timeout");
  fault_ = true;
  return std::nullopt;
}

void StepClock::open_period(Clock::time_point now) {
  if (now > tick() + cfg_.period / 2) ++n_.overruns;  // published more than P/2 late
  plant_.publish(k_);
  open_ = true;
}

void StepClock::close_period() {
  if (!u_k_) {
    ++n_.missed;
    if (worth_logging(n_.missed))
      rep_.log(Level::warn, "step " + std::to_string(k_) + ": command missed its period, holding the latest (step " +
                                (latest_step_ ? std::to_string(*latest_step_) : std::string("none")) + ") [" +
                                std::to_string(n_.missed) + " missed]");
    rep_.event(msg::RunEventKind::EVENT_DEADLINE_MISS, k_,
               "command u(k) not received within the period; latest command held");
  } else {
    ++n_.on_time;
    latest_step_ = k_;
    u_latest_ = *u_k_;
  }
  plant_.apply(u_latest_);
  u_k_.reset();
  open_ = false;
  ++k_;
}

bool StepClock::realtime_command() {
  if (!open_ || !u_k_) return false;
  close_period();
  return !running();
}

std::optional<Clock::time_point> StepClock::realtime_due() const {
  if (!running()) return std::nullopt;
  return open_ ? period_end() : tick();
}

void StepClock::realtime_tick(Clock::time_point now) {
  if (open_) {
    if (now < period_end()) return;
    close_period();
  }
  if (running() && now >= tick()) open_period(now);
}

}  // namespace tsmpc::loop
