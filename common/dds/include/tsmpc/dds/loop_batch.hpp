#pragma once
// LoopBatch (idl/tsmpc.idl): the loop samples a writer recorded, gathered into one DDS sample per
// batch, so that an observer (the bridge) receives one delivery per batch instead of one per loop
// sample: about seven deliveries per step were the bridge's cost (docs/performance.md, "The
// bridge"). LoopBatcher fills them (the recorder, tsmpc-replay); LoopBatchGaps reads the counts
// they carry on the receiving side. Per-step path: no (the recorder's batches, off the loop).
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/topics.hpp>

namespace tsmpc::dds {

// The loop topics in the order of LoopBatch's arrays (before, foreign).
enum class BatchTopic : std::size_t { plant_state, membership, local_control, command };
inline constexpr std::size_t kBatchTopics = 4;
// The IDL's bounds of LoopBatch's sequences, in BatchTopic order.
inline constexpr std::array<std::size_t, kBatchTopics> kBatchCapacity = {16, 16, 56, 16};
using BatchCounts = std::array<std::uint64_t, kBatchTopics>;

msg::SampleTimes sample_times(std::int64_t recv_ns, std::int64_t src_ns);

class LoopBatcher {
 public:
  // Run `run_id` begins: its batches' counts start from 0.
  void begin(const std::string& run_id);
  // Adds a sample of the run with the times it was received; a full array closes the batch.
  void add(const msg::PlantState& s, const msg::SampleTimes& t);
  void add(const msg::Membership& s, const msg::SampleTimes& t);
  void add(const msg::LocalControl& s, const msg::SampleTimes& t);
  void add(const msg::Command& s, const msg::SampleTimes& t);
  // The run's samples not admitted so far, per loop topic (carried by the next batches).
  void set_foreign(const BatchCounts& foreign) { foreign_ = foreign; }
  // The batches of what was added since the last call, oldest first: none when nothing was,
  // unless `last`, which marks the final batch of the run (written even empty).
  std::vector<msg::LoopBatch> take(bool last = false);
  // An empty batch: what a newly matched reader is greeted with (it then knows that the writer
  // matched it, so the next batch reaches it).
  msg::LoopBatch greeting();
  bool empty() const { return pending_ == 0; }

 private:
  template <class Stamped, class T>
  void push(std::vector<Stamped>& into, BatchTopic topic, const T& s, const msg::SampleTimes& t);
  msg::LoopBatch open_batch();
  void close();

  std::string run_id_;
  std::uint64_t seq_ = 0;
  BatchCounts sent_{};     // samples in the batches closed so far
  BatchCounts foreign_{};
  msg::LoopBatch current_;
  std::size_t pending_ = 0;  // samples in current_ and ready_
  std::vector<msg::LoopBatch> ready_;
};

// The receiving side of one writer's batches: what never arrived (a batch lost), per loop topic,
// from the counts each batch carries; a reader that joins a run late counts nothing before its
// first batch.
class LoopBatchGaps {
 public:
  void accept(const msg::LoopBatch& b);
  std::uint64_t lost(BatchTopic t) const { return lost_[static_cast<std::size_t>(t)]; }
  // The writer's count of the run's samples not admitted (the last batch's).
  std::uint64_t foreign(BatchTopic t) const { return foreign_[static_cast<std::size_t>(t)]; }
  std::uint64_t batches() const { return batches_; }

 private:
  std::string run_id_;
  bool started_ = false;
  BatchCounts expected_{}, lost_{}, foreign_{};
  std::uint64_t batches_ = 0;
};

// The writing side: a LoopBatcher and its writer (qos::loop_batch_writer), which greets each reader
// that matched with an empty batch. Samples are worth batching only while a reader is matched
// (greet's answer): without a viewer a batch costs nothing.
//
// The readers are BEST_EFFORT (qos::loop_batch_reader), and a reader whose own side of the match
// is not done yet drops what reaches it: the greeting is written as soon as the writer's side
// matched, so it is repeated every kGreetingRepeat until a batch with samples was written (which
// the reader can only have had from a writer that matched it).
class LoopBatchWriter {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr auto kGreetingRepeat = std::chrono::milliseconds(100);

  explicit LoopBatchWriter(ParticipantPtr p) : writer_(std::move(p), qos::loop_batch_writer()) {}
  // Wakes a WaitSet when a reader matches or leaves (greet() reads and clears it).
  fdds::StatusCondition& matched_condition() { return writer_.condition(fdds::StatusMask::publication_matched()); }
  // Greets the readers matched since the last call, and greets again when a repetition is due
  // (greeting_due); true while any reader is matched.
  bool greet(Clock::time_point now = Clock::now());
  // When greet() must be called next to repeat the greeting; none when no repetition is pending.
  std::optional<Clock::time_point> greeting_due() const;
  int matched() const { return writer_.matched(); }
  LoopBatcher& batcher() { return batcher_; }
  // Writes what the batcher holds (LoopBatcher::take); returns the writes that failed.
  std::size_t send(bool last = false);

 private:
  Writer<msg::LoopBatch> writer_;
  LoopBatcher batcher_;
  int greeted_ = 0;
  bool repeating_ = false;  // greeted, and no batch with samples written since
  Clock::time_point greeted_at_{};
};

}  // namespace tsmpc::dds
