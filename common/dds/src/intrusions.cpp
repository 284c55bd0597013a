#include <tsmpc/dds/intrusions.hpp>

#include <sstream>

namespace tsmpc::dds {

std::string Intrusion::text() const {
  return "writer " + writer + " of participant '" + participant + "' (announced: " + announced + ") on " + topic +
         ": " + admission::to_string(verdict) + "; its samples are not acted on";
}

Intrusion Intrusion::of(const std::string& topic, const Guid& writer, const PeerTable::Peer* peer,
                        admission::Verdict v) {
  Intrusion i;
  i.topic = topic;
  std::ostringstream g;
  g << writer;
  i.writer = g.str();
  if (peer) {
    i.participant = peer->name;
    if (peer->announced) i.announced = "service=" + peer->announced->service + " deployment=" + peer->announced->deployment;
  }
  if (i.announced.empty()) i.announced = "none";
  i.verdict = v;
  return i;
}

void IntrusionLog::set_sink(Sink sink) {
  std::lock_guard lock(sink_mutex_);
  sink_ = std::move(sink);
}

bool IntrusionLog::report(const Intrusion& i, const Guid& writer) {
  {
    std::lock_guard lock(mutex_);
    if (!reported_.insert(writer).second) return false;
  }
  std::lock_guard lock(sink_mutex_);
  if (sink_) sink_(i);
  return true;
}

bool IntrusionLog::reported(const Guid& writer) const {
  std::lock_guard lock(mutex_);
  return reported_.count(writer) > 0;
}

}  // namespace tsmpc::dds
