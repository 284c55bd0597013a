#include "view/flusher.hpp"

namespace tsmpc::view {

Flusher::Flusher(Hub& hub, Outlet& out, std::chrono::milliseconds period, size_t send_buffer)
    : hub_(hub), out_(out), period_(period), send_buffer_(send_buffer) {}

void Flusher::notify() {
  if (pending_.exchange(true)) return;
  if (period_.count() == 0) {
    out_.post([this] { flush(); });
    return;
  }
  // The timer is set on the server's thread, which owns the server's timers.
  out_.post([this] { out_.after(period_, [this] { flush(); }); });
}

void Flusher::flush() {
  // Cleared first: a sample published while this flush runs schedules the next one.
  pending_.store(false);
  bool backlog = false;
  for (const uint64_t c : hub_.clients()) {
    while (out_.buffered(c) < send_buffer_ && hub_.next_frame(c, frame_)) out_.send_binary(c, frame_);
    backlog |= hub_.queued(c) > 0;
  }
  // Nothing else would wake a client whose queue is left once the DDS side goes quiet.
  if (backlog && !retry_armed_) {
    retry_armed_ = true;
    out_.after(kRetry, [this] {
      retry_armed_ = false;
      flush();
    });
  }
}

}  // namespace tsmpc::view
