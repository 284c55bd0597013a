#include <tsmpc/dds/run_events.hpp>

#include <utility>

#include <tsmpc/dds/qos.hpp>

namespace tsmpc::dds {

EventWatcher::EventWatcher(ParticipantPtr p) : p_(p), reader_(std::move(p), qos::run_event_reader()) {}

bool EventWatcher::poll() {
  msg::RunEvent e;
  while (reader_.take(e)) {
    const bool ready = e.kind() == msg::RunEventKind::EVENT_READY;
    const bool stop = e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant";
    const bool lost = e.kind() == msg::RunEventKind::EVENT_WRITER_LOST;
    if (!ready && !stop && !lost) continue;
    if (!p_->announced_as(reader_.last_writer(), e.source().to_string())) {
      ++unannounced_;
      continue;
    }
    if (lost)
      released_[e.source().to_string()].insert(e.writer().to_string());
    else if (ready)
      ready_from_.emplace(e.source().to_string(), eprosima::fastrtps::rtps::iHandle2GUID(reader_.last_writer()).guidPrefix);
    else
      stopped_ = true;
  }
  return stopped_;
}

std::string EventWatcher::missing(const std::vector<std::string>& services) const {
  std::string m;
  for (const auto& s : services) m += ready(s) ? "" : " " + s;
  return m;
}

const std::set<std::string>& EventWatcher::released(const std::string& service) const {
  static const std::set<std::string> none;
  const auto it = released_.find(service);
  return it == released_.end() ? none : it->second;
}

std::optional<GuidPrefix> EventWatcher::ready_participant(const std::string& service) const {
  const auto it = ready_from_.find(service);
  if (it == ready_from_.end()) return std::nullopt;
  return it->second;
}

}  // namespace tsmpc::dds
