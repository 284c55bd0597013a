#pragma once
// The end of the view of a run, after the plant's stop: the wait for the recorder's last batch
// (bounded, and none once the recorder is gone), then each client closed as soon as what the
// bridge held for it went to its socket (its queues, then the server's send queue), the close
// frame behind everything, so that a client that stalled and resumes still gets the run's end and
// answers the close only after reading it; at the close timeout, the clients left are cut, with
// what was still held for them. A state machine with time passed in: the bridge's main does what
// it says (unit-tested in tests/bridge with a fake clock).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

namespace tsmpc::view {

using Clock = std::chrono::steady_clock;

// What the bridge holds for a client now.
struct ClientHold {
  uint64_t client = 0;
  size_t queued = 0;    // samples in its queues (Hub::queued)
  size_t buffered = 0;  // bytes in the server's send queue for it (WsServer::buffered)
  uint64_t dropped = 0;  // samples dropped for it while it was too slow (Hub::dropped)
};

// Send the client its final statuses, then the close frame with this handshake bound.
struct CloseOrder {
  uint64_t client = 0;
  std::chrono::milliseconds handshake{0};
  uint64_t dropped = 0;
  std::string line() const;  // the log line (info)
};

// A client still there at the deadline, and what it is cut with.
struct Cut {
  ClientHold hold;
  bool close_sent = false;  // its close is unanswered: it has not read everything
  std::string line(double close_timeout_s) const;  // the log line (warning)
};

struct ClosingStep {
  std::vector<CloseOrder> close;
  std::vector<Cut> cut;  // at the deadline: every client left
  bool stop = false;     // stop the server: every client is gone, or cut
};

class RunEnd {
 public:
  // How long after the stop the recorder's last batch is waited for: its drain (the recorder's
  // --drain-timeout, 5 s by default) and a margin.
  static constexpr auto kLastBatchWait = std::chrono::seconds(8);
  // How often the waits look again.
  static constexpr auto kPoll = std::chrono::milliseconds(10);

  // `stopped`: when the bridge began ending (the plant's stop seen).
  RunEnd(Clock::time_point stopped, Clock::duration close_timeout);

  // Whether to go on waiting for the recorder's last batch: it has not come, the recorder is
  // still matched, and kLastBatchWait has not passed.
  bool awaiting_last(Clock::time_point now, bool last_seen, bool recorder_matched) const;
  // The clients get the close timeout from `now` on.
  void begin_closing(Clock::time_point now);
  // After begin_closing, every kPoll until `stop`: which clients to close now (nothing held for
  // them, not closed yet), or, at the deadline, every client left to cut.
  ClosingStep step(Clock::time_point now, const std::vector<ClientHold>& clients);

 private:
  Clock::time_point last_deadline_;
  Clock::duration close_timeout_;
  Clock::time_point close_deadline_{};
  std::set<uint64_t> closing_;  // close frame sent
};

}  // namespace tsmpc::view
