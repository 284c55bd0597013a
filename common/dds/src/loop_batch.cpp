#include <tsmpc/dds/loop_batch.hpp>

#include <utility>

namespace tsmpc::dds {

namespace {
std::size_t index(BatchTopic t) { return static_cast<std::size_t>(t); }
}  // namespace

msg::SampleTimes sample_times(std::int64_t recv_ns, std::int64_t src_ns) {
  msg::SampleTimes t;
  t.recv_ns(recv_ns);
  t.src_ns(src_ns);
  return t;
}

void LoopBatcher::begin(const std::string& run_id) {
  run_id_ = run_id;
  sent_ = {};
  foreign_ = {};
  pending_ = 0;
  ready_.clear();
  current_ = open_batch();
}

msg::LoopBatch LoopBatcher::open_batch() {
  msg::LoopBatch b;
  b.run_id(run_id_);
  b.before(sent_);
  return b;
}

void LoopBatcher::close() {
  sent_[index(BatchTopic::plant_state)] += current_.states().size();
  sent_[index(BatchTopic::membership)] += current_.memberships().size();
  sent_[index(BatchTopic::local_control)] += current_.local_controls().size();
  sent_[index(BatchTopic::command)] += current_.commands().size();
  ready_.push_back(std::exchange(current_, open_batch()));
}

template <class Stamped, class T>
void LoopBatcher::push(std::vector<Stamped>& into, BatchTopic topic, const T& s, const msg::SampleTimes& t) {
  Stamped st;
  st.times(t);
  st.sample(s);
  into.push_back(std::move(st));
  ++pending_;
  if (into.size() == kBatchCapacity[index(topic)]) close();
}

void LoopBatcher::add(const msg::PlantState& s, const msg::SampleTimes& t) {
  push(current_.states(), BatchTopic::plant_state, s, t);
}
void LoopBatcher::add(const msg::Membership& s, const msg::SampleTimes& t) {
  push(current_.memberships(), BatchTopic::membership, s, t);
}
void LoopBatcher::add(const msg::LocalControl& s, const msg::SampleTimes& t) {
  push(current_.local_controls(), BatchTopic::local_control, s, t);
}
void LoopBatcher::add(const msg::Command& s, const msg::SampleTimes& t) {
  push(current_.commands(), BatchTopic::command, s, t);
}

std::vector<msg::LoopBatch> LoopBatcher::take(bool last) {
  const bool open_has_samples = !current_.states().empty() || !current_.memberships().empty() ||
                                !current_.local_controls().empty() || !current_.commands().empty();
  if (open_has_samples || (last && ready_.empty())) close();
  std::vector<msg::LoopBatch> out = std::move(ready_);
  ready_.clear();
  pending_ = 0;
  for (auto& b : out) {
    b.seq(seq_++);
    b.foreign(foreign_);
  }
  if (last && !out.empty()) out.back().last(true);
  return out;
}

msg::LoopBatch LoopBatcher::greeting() {
  msg::LoopBatch b = open_batch();
  b.seq(seq_++);
  b.foreign(foreign_);
  return b;
}

void LoopBatchGaps::accept(const msg::LoopBatch& b) {
  ++batches_;
  const std::string run = b.run_id().to_string();
  if (!started_ || run != run_id_) {  // a run we join here: nothing before counts as lost
    started_ = true;
    run_id_ = run;
    expected_ = b.before();
  }
  const std::array<std::size_t, kBatchTopics> sizes = {b.states().size(), b.memberships().size(),
                                                       b.local_controls().size(), b.commands().size()};
  for (std::size_t t = 0; t < kBatchTopics; ++t) {
    const std::uint64_t before = b.before()[t];
    if (before < expected_[t]) continue;  // a batch older than one already counted (never over SHM)
    lost_[t] += before - expected_[t];
    expected_[t] = before + sizes[t];
  }
  foreign_ = b.foreign();
}

bool LoopBatchWriter::greet(Clock::time_point now) {
  const int m = writer_.matched();
  const bool joined = m > greeted_;
  greeted_ = m;
  if (m == 0) {
    repeating_ = false;
    return false;
  }
  if (joined || (repeating_ && now - greeted_at_ >= kGreetingRepeat)) {
    writer_.write(batcher_.greeting());
    repeating_ = true;
    greeted_at_ = now;
  }
  return true;
}

std::optional<LoopBatchWriter::Clock::time_point> LoopBatchWriter::greeting_due() const {
  if (!repeating_) return std::nullopt;
  return greeted_at_ + kGreetingRepeat;
}

std::size_t LoopBatchWriter::send(bool last) {
  std::size_t failed = 0;
  for (const auto& b : batcher_.take(last)) {
    if (!writer_.write(b)) ++failed;
    else if (!b.states().empty() || !b.memberships().empty() || !b.local_controls().empty() || !b.commands().empty())
      repeating_ = false;
  }
  return failed;
}

}  // namespace tsmpc::dds
