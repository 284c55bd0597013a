#pragma once
// What the bridge keeps per WebSocket client: its subscriptions and, per subscribed channel and
// instance (a sample's DDS key: the region of a local control), a bounded queue of the samples
// waiting to be sent (the oldest of that queue is dropped when it is full, and counted), as DDS
// keeps the last samples per instance. So a slow or stalled client costs the DDS side one bounded
// push and never waits, and keeps the newest samples of every topic and instance, whatever bursts
// of another (a region whose samples reached the recorder late) arrive after them. Frames leave
// in the order the samples were offered. A client that subscribes during the run first gets the
// run so far from the Hub's History (the samples it forwarded, up to a bound), then what comes
// after, so a page opened late still draws from step 0. The Hub holds every
// session behind one mutex: the DDS receive threads publish into it, the WebSocket thread
// drains it. No network or DDS code here (unit-tested in tests/bridge).
#include <atomic>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "view/protocol.hpp"

namespace tsmpc::view {

// One DDS sample as received: its channel, instance, receive time and CDR bytes (encapsulation
// included).
struct Sample {
  uint32_t channel = 0;
  uint32_t instance = 0;  // its key within the topic (a region); 0 for a topic of one instance
  uint64_t receive_time_ns = 0;
  std::shared_ptr<const std::vector<uint8_t>> cdr;  // shared by every client's queue
};

// The run as the bridge forwarded it, for the clients that subscribe late: every sample of the
// channels that are not durable, in the order published, the newest `capacity` of them (0: none).
// Indexes are absolute (they keep counting when the oldest is let go). Not thread-safe (the Hub's
// mutex).
class History {
 public:
  explicit History(size_t capacity) : capacity_(capacity) {}
  void append(const Sample& s);
  size_t begin() const { return first_; }              // the oldest held
  size_t end() const { return first_ + log_.size(); }  // one past the newest
  const Sample& at(size_t i) const { return log_[i - first_]; }
  size_t capacity() const { return capacity_; }

 private:
  size_t capacity_;
  size_t first_ = 0;
  std::deque<Sample> log_;
};

class Session {
 public:
  // capacity: samples queued at most per subscribed channel and instance.
  Session(const std::vector<Channel>& channels, size_t capacity);

  // A text message of the client: subscriptions applied; returns the status messages (JSON) to
  // send back: one error per malformed message, unknown channel, duplicate or unknown id.
  std::vector<std::string> handle_text(std::string_view text);
  // A binary message of the client: we advertise no clientPublish, so it is an error status.
  std::string handle_binary(size_t size) const;

  // Queues s for the subscription of its channel (if any); drops the oldest of its channel and
  // instance when that queue is full.
  void offer(const Sample& s);
  // Sends h's samples of `channels` (by channel id - 1) held now, after what was offered before and
  // before what is offered from now on; never dropped for a slow client (they are read from h as
  // the socket takes them). h outlives the session. Returns a warning status when h no longer holds
  // the run's beginning.
  std::optional<std::string> replay(const History& h, std::vector<bool> channels);
  // The next message-data frame (the oldest offered of all queues, a replay in its place) into out;
  // false when nothing is queued.
  bool next_frame(std::vector<uint8_t>& out);
  // Samples queued, and those a replay has still to read (at most; of every channel).
  size_t queued() const;
  // Samples dropped for this client (queue full), total.
  uint64_t dropped() const { return dropped_total_; }
  // A warning status naming the channels with drops since the last call; nullopt if none.
  std::optional<std::string> drop_report();
  // The subscription id of a channel, if subscribed.
  std::optional<uint32_t> subscription_of(uint32_t channel) const;

 private:
  struct Queued {
    uint64_t order;  // when it was offered, over every channel
    Sample sample;
  };
  struct Replay {
    const History* history;
    std::vector<bool> channels;  // by channel id - 1
    size_t next, end;            // History indexes still to read
    uint64_t after;              // queued samples offered before it (order < after) go first
  };
  std::deque<Queued>* oldest_queue();
  bool next_replayed(Replay& r, std::vector<uint8_t>& out);
  std::vector<std::string> topics_;  // by channel id - 1
  size_t capacity_;
  std::map<uint32_t, uint32_t> by_subscription_;  // subscription id -> channel id
  std::map<uint32_t, uint32_t> by_channel_;       // channel id -> subscription id
  std::map<uint64_t, std::deque<Queued>> queues_;  // by channel id << 32 | instance
  size_t queued_ = 0;
  uint64_t offered_ = 0;
  std::map<uint32_t, uint64_t> dropped_since_report_;  // channel -> count
  uint64_t dropped_total_ = 0;
  uint64_t replay_dropped_since_report_ = 0;
  std::deque<Replay> replays_;
};

// Every client session. Thread-safe.
class Hub {
 public:
  // capacity: a client's queue per channel and instance; history: samples of the run held for the
  // clients that subscribe late (0: none; then only subscribed channels are serialised).
  Hub(std::vector<Channel> channels, size_t capacity, size_t history = 0);
  const std::vector<Channel>& channels() const { return channels_; }
  // The channel of a topic; nullopt when not advertised.
  std::optional<uint32_t> channel_of(std::string_view topic) const;

  void open(uint64_t client);
  void close(uint64_t client);
  std::vector<std::string> handle_text(uint64_t client, std::string_view text);
  std::string handle_binary(uint64_t client, size_t size);

  // Whether any client subscribes to `channel` now, it is durable, or a history is held (lock-free:
  // the DDS side skips serialising samples nobody wants).
  bool wanted(uint32_t channel) const;
  // Queues s for every client subscribed to its channel; returns whether any was. A durable
  // channel's sample is also kept, the newest per instance, for the clients that subscribe later;
  // another channel's is appended to the history.
  bool publish(const Sample& s);
  bool next_frame(uint64_t client, std::vector<uint8_t>& out);
  size_t queued(uint64_t client) const;
  std::vector<uint64_t> clients() const;
  std::optional<std::string> drop_report(uint64_t client);
  uint64_t dropped(uint64_t client) const;

 private:
  void recount();  // subscribers_ from the sessions (under mutex_)
  std::vector<Channel> channels_;
  size_t capacity_;
  mutable std::mutex mutex_;
  std::map<uint64_t, std::unique_ptr<Session>> sessions_;
  std::map<std::pair<uint32_t, uint32_t>, Sample> newest_;  // durable channels: (channel, instance)
  History history_;
  std::unique_ptr<std::atomic<int>[]> subscribers_;  // per channel index (id - 1)
};

}  // namespace tsmpc::view
