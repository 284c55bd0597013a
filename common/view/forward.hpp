#pragma once
// The bridge's DDS side: each topic's samples re-serialised for its channel (Encoder), a topic's
// reader forwarded to its channel (Forward), and the loop topics taken from the recorder's
// batches (LoopForward), with the counts of what was not forwarded; and the thread that watches
// the signals and the handlers (Watcher). The only part of common/view with DDS in it
// (tsmpc_view_dds); the bridge's main chooses the readers' QoS and wires them.
// Per-step path: no (the bridge is an observer, off the loop; docs/architecture.md).
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/loop_batch.hpp>
#include <tsmpc/dds/signals.hpp>

#include "view/session.hpp"
#include "view/unforwarded.hpp"

namespace tsmpc::view {

namespace fdds = eprosima::fastdds::dds;

// ns since the Unix epoch: the receive time of a sample the middleware gave none.
int64_t wall_ns();

// The samples of one topic to its channel: the type that re-serialises them (the CDR bytes
// Foxglove's `cdr` encoding expects, encapsulation header included) and what failed.
template <class T>
class Encoder {
 public:
  explicit Encoder(uint32_t channel) : channel_(channel), payload_(type_.m_typeSize) {}
  // Receive thread (under the service mutex). Returns whether any client got it.
  bool publish(Hub& hub, const T& s, int64_t receive_ns) {
    if (!hub.wanted(channel_)) return false;
    payload_.length = 0;
    payload_.pos = 0;
    if (!type_.serialize(const_cast<T*>(&s), &payload_)) {
      ++failures_;
      return false;
    }
    auto bytes = std::make_shared<const std::vector<uint8_t>>(payload_.data, payload_.data + payload_.length);
    uint32_t instance = 0;  // the key the client's queues keep the newest of (a region)
    if constexpr (requires { s.region(); }) instance = s.region();
    return hub.publish(
        {channel_, instance, static_cast<uint64_t>(receive_ns > 0 ? receive_ns : wall_ns()), std::move(bytes)});
  }
  uint64_t failures() const { return failures_; }

 private:
  uint32_t channel_;
  typename dds::TypeTraits<T>::PubSubType type_;
  eprosima::fastrtps::rtps::SerializedPayload_t payload_;
  uint64_t failures_ = 0;
};

// One DDS topic forwarded to its channel (the hub's channel of `topic`): its reader, its encoder
// and the counts.
template <class T>
class Forward {
 public:
  Forward(dds::ParticipantPtr p, const fdds::DataReaderQos& q, const char* topic, const Hub& hub)
      : reader_(std::move(p), q, topic), topic_(topic), encoder_(*hub.channel_of(topic)) {}

  // Receive thread (under the service mutex): everything that arrived to the hub. Returns
  // whether any client got something.
  bool drain(Hub& hub) {
    bool any = false;
    T s;
    fdds::SampleInfo info;
    while (reader_.take(s, info)) {
      if (on_sample) on_sample(s, reader_.last_writer());
      any |= encoder_.publish(hub, s, info.reception_timestamp.to_ns());
    }
    return any;
  }
  dds::Reader<T>& reader() { return reader_; }
  // Samples lost before the bridge (best effort). Never with the service mutex held: Fast DDS
  // holds the reader's mutex while a handler waits for the service mutex (lock order reader -> service).
  uint64_t lost() const {
    fdds::SampleLostStatus st;
    reader_.get()->get_sample_lost_status(st);
    return static_cast<uint64_t>(st.total_count);
  }
  // What the bridge did not forward, as a line, when it changed since the last call (service mutex
  // held; `lost` from lost(), taken before).
  std::optional<std::string> report(uint64_t lost) {
    return unforwarded_.report(topic_, reader_.foreign(), lost, encoder_.failures(), "not forwarded");
  }
  std::function<void(const T&, const fdds::InstanceHandle_t&)> on_sample;  // e.g. the stop watch

 private:
  dds::Reader<T> reader_;
  const char* topic_;
  Encoder<T> encoder_;
  Unforwarded unforwarded_;
};

// The loop topics, from the recorder's batches (which pass admission: the recorder's only): each
// sample to its topic's channel with the recorder's receive time, in receive order
// (receive_order.hpp); the counts of what the recorder did not admit and of lost batches come
// with them (dds/loop_batch.hpp).
class LoopForward {
 public:
  LoopForward(dds::ParticipantPtr p, const Hub& hub);

  // Receive thread (under the service mutex).
  bool drain(Hub& hub);
  dds::Reader<msg::LoopBatch>& reader() { return reader_; }
  // A batch came: the recorder matched this reader, so what it records from now on reaches it.
  bool greeted() const { return greeted_.load(); }
  // The recorder's last batch of a run came.
  bool last_seen() const { return last_.load(); }
  // Lines for what changed (service mutex held).
  std::vector<std::string> report();

 private:
  dds::Reader<msg::LoopBatch> reader_;
  Encoder<msg::PlantState> states_;
  Encoder<msg::Membership> mems_;
  Encoder<msg::LocalControl> locals_;
  Encoder<msg::Command> cmds_;
  dds::LoopBatchGaps gaps_;
  std::array<Unforwarded, dds::kBatchTopics + 1> u_;  // the loop topics, then the batches themselves
  std::atomic<bool> greeted_{false}, last_{false};
};

// A thread that waits for SIGINT/SIGTERM or a failed reader handler, then runs `end` (stops the
// server); and runs `greeted` once when `greeting` is triggered (the recorder's first batch came:
// the bridge's READY), on its own thread, not a reader's.
class Watcher {
 public:
  Watcher(dds::ShutdownSignal& sig, std::vector<dds::DataCallbackGuard>& guards, fdds::GuardCondition& greeting,
          std::function<void()> greeted, std::function<void()> end);
  ~Watcher() { join(); }
  Watcher(const Watcher&) = delete;
  Watcher& operator=(const Watcher&) = delete;
  // The thread runs `end` (again, harmless once the server stopped) and leaves; joined.
  void join();

 private:
  void run(dds::ShutdownSignal& sig, std::vector<dds::DataCallbackGuard>& guards, fdds::GuardCondition& greeting);
  fdds::GuardCondition done_;
  dds::Waiter w_;
  std::function<void()> greeted_, end_;
  std::thread thread_;
};

}  // namespace tsmpc::view
