#include "view/forward.hpp"

#include <chrono>

#include "view/receive_order.hpp"

namespace tsmpc::view {

namespace {

template <class Stamped>
std::vector<int64_t> receive_times(const std::vector<Stamped>& samples) {
  std::vector<int64_t> t;
  t.reserve(samples.size());
  for (const auto& s : samples) t.push_back(s.times().recv_ns());
  return t;
}

}  // namespace

int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

LoopForward::LoopForward(dds::ParticipantPtr p, const Hub& hub)
    : reader_(std::move(p), dds::qos::loop_batch_reader()),
      states_(*hub.channel_of(dds::topic::plant_state)),
      mems_(*hub.channel_of(dds::topic::membership)),
      locals_(*hub.channel_of(dds::topic::local_control)),
      cmds_(*hub.channel_of(dds::topic::command)) {}

bool LoopForward::drain(Hub& hub) {
  bool any = false;
  msg::LoopBatch b;
  while (reader_.take(b)) {
    greeted_.store(true);
    gaps_.accept(b);
    const auto& st = b.states();
    const auto& me = b.memberships();
    const auto& lo = b.local_controls();
    const auto& co = b.commands();
    // The arrays in BatchTopic order.
    for (const auto [array, i] :
         receive_order({receive_times(st), receive_times(me), receive_times(lo), receive_times(co)})) {
      switch (static_cast<dds::BatchTopic>(array)) {
        case dds::BatchTopic::plant_state: any |= states_.publish(hub, st[i].sample(), st[i].times().recv_ns()); break;
        case dds::BatchTopic::membership: any |= mems_.publish(hub, me[i].sample(), me[i].times().recv_ns()); break;
        case dds::BatchTopic::local_control: any |= locals_.publish(hub, lo[i].sample(), lo[i].times().recv_ns()); break;
        case dds::BatchTopic::command: any |= cmds_.publish(hub, co[i].sample(), co[i].times().recv_ns()); break;
      }
    }
    last_.store(b.last());
  }
  return any;
}

std::vector<std::string> LoopForward::report() {
  using BT = dds::BatchTopic;
  const std::array<const char*, dds::kBatchTopics> topics = {dds::topic::plant_state, dds::topic::membership,
                                                             dds::topic::local_control, dds::topic::command};
  const std::array<uint64_t, dds::kBatchTopics> failures = {states_.failures(), mems_.failures(), locals_.failures(),
                                                            cmds_.failures()};
  std::vector<std::string> lines;
  for (std::size_t t = 0; t < dds::kBatchTopics; ++t)
    if (auto l = u_[t].report(topics[t], gaps_.foreign(BT(t)), gaps_.lost(BT(t)), failures[t],
                              "by the recorder: not recorded, not forwarded"))
      lines.push_back(std::move(*l));
  if (auto l = u_[dds::kBatchTopics].report(dds::topic::loop_batch, reader_.foreign(), 0, 0, "not forwarded"))
    lines.push_back(std::move(*l));
  return lines;
}

Watcher::Watcher(dds::ShutdownSignal& sig, std::vector<dds::DataCallbackGuard>& guards,
                 fdds::GuardCondition& greeting, std::function<void()> greeted, std::function<void()> end)
    : greeted_(std::move(greeted)), end_(std::move(end)) {
  w_.attach(sig.guard());
  w_.attach(done_);
  w_.attach(greeting);
  for (auto& g : guards) w_.attach(g.failed());
  thread_ = std::thread([this, &sig, &guards, &greeting] { run(sig, guards, greeting); });
}

void Watcher::join() {
  if (!thread_.joinable()) return;
  done_.set_trigger_value(true);
  thread_.join();
}

void Watcher::run(dds::ShutdownSignal& sig, std::vector<dds::DataCallbackGuard>& guards,
                  fdds::GuardCondition& greeting) {
  bool ready = false;
  for (;;) {
    w_.wait_forever();
    if (sig.requested() || done_.get_trigger_value()) break;
    bool failed = false;
    for (auto& g : guards) failed |= g.failed().get_trigger_value();
    if (failed) break;
    if (!ready && greeting.get_trigger_value()) {
      ready = true;
      greeting.set_trigger_value(false);
      greeted_();
    }
  }
  end_();
}

}  // namespace tsmpc::view
