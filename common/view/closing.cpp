#include "view/closing.hpp"

#include <fmt/format.h>

namespace tsmpc::view {

std::string CloseOrder::line() const {
  return fmt::format("client {}: its queues are sent ({} samples dropped for it): closing behind them", client, dropped);
}

std::string Cut::line(double close_timeout_s) const {
  return fmt::format("client {}: not done within --close-timeout {} s: cut, {}; {} samples still queued and {} bytes "
                     "in the server's send queue dropped, beside the {} dropped while it was too slow",
                     hold.client, close_timeout_s, close_sent ? "its close unanswered (not all read)" : "never closed",
                     hold.queued, hold.buffered, hold.dropped);
}

RunEnd::RunEnd(Clock::time_point stopped, Clock::duration close_timeout)
    : last_deadline_(stopped + kLastBatchWait), close_timeout_(close_timeout) {}

bool RunEnd::awaiting_last(Clock::time_point now, bool last_seen, bool recorder_matched) const {
  return !last_seen && recorder_matched && now < last_deadline_;
}

void RunEnd::begin_closing(Clock::time_point now) { close_deadline_ = now + close_timeout_; }

ClosingStep RunEnd::step(Clock::time_point now, const std::vector<ClientHold>& clients) {
  ClosingStep s;
  if (now >= close_deadline_) {
    for (const auto& c : clients) s.cut.push_back({c, closing_.count(c.client) > 0});
    s.stop = true;
    return s;
  }
  // The handshake's own bound is later than ours: the deadline above cuts and says so.
  const auto handshake = std::chrono::duration_cast<std::chrono::milliseconds>(close_deadline_ - now) +
                         std::chrono::seconds(1);
  for (const auto& c : clients) {
    if (closing_.count(c.client) || c.queued > 0 || c.buffered > 0) continue;
    closing_.insert(c.client);
    s.close.push_back({c.client, handshake, c.dropped});
  }
  // A close frame sent does not remove its client: it leaves once it answered.
  s.stop = clients.empty();
  return s;
}

}  // namespace tsmpc::view
