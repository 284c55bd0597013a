#pragma once
// The bridge's sends, batched. The DDS receive threads queue samples in the Hub and notify(); the
// server's thread then flushes once per period at most, so it and the client wake up once per
// batch, not once per sample. A flush hands each client frames while the server's send queue for
// it holds less than `send_buffer` bytes: beyond, the samples wait in the client's own queues
// (oldest dropped, counted), and that client is retried a little later. No network code (the
// server is an Outlet); unit-tested in tests/bridge with a fake one.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <vector>

#include "view/outlet.hpp"
#include "view/session.hpp"

namespace tsmpc::view {

class Flusher {
 public:
  // How soon a client whose send queue was full is tried again.
  static constexpr std::chrono::milliseconds kRetry{5};

  // period 0: a flush as soon as the server's thread gets to it.
  Flusher(Hub& hub, Outlet& out, std::chrono::milliseconds period, size_t send_buffer);
  Flusher(const Flusher&) = delete;
  Flusher& operator=(const Flusher&) = delete;

  // Any thread, after samples were published: schedules a flush unless one is pending.
  void notify();
  // Server thread: sends what the clients' queues hold, as far as each send queue takes it.
  void flush();

 private:
  Hub& hub_;
  Outlet& out_;
  std::chrono::milliseconds period_;
  size_t send_buffer_;
  std::atomic<bool> pending_{false};
  bool retry_armed_ = false;  // server thread
  std::vector<uint8_t> frame_;  // server thread
};

}  // namespace tsmpc::view
