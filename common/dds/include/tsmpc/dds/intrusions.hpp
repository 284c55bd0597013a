#pragma once
// Writers the deployment does not expect on a loop topic (admission.hpp): each one is reported
// once, to a sink the service sets (ServiceContext publishes an intrusion event from a thread of
// its own). Called from the middleware's threads and the readers' taking threads.
#include <functional>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include <tsmpc/dds/admission.hpp>
#include <tsmpc/dds/peer_table.hpp>

namespace tsmpc::dds {

struct Intrusion {
  std::string topic;
  std::string writer;       ///< its GUID
  std::string participant;  ///< its participant's name as discovered ("" when unknown)
  std::string announced;    ///< its announcement, "service=... deployment=...", or "none"
  admission::Verdict verdict;
  std::string text() const;  ///< one line naming all of the above

  // The intrusion of `writer` on `topic`, judged `v`; `peer`: what discovery knows of its participant.
  static Intrusion of(const std::string& topic, const Guid& writer, const PeerTable::Peer* peer, admission::Verdict v);
};

class IntrusionLog {
 public:
  using Sink = std::function<void(const Intrusion&)>;
  // Must not block (it runs on the middleware's threads). nullptr: no more reports.
  void set_sink(Sink sink);
  // Delivers `i` to the sink unless its writer was reported already; true when delivered now.
  bool report(const Intrusion& i, const Guid& writer);
  // Whether `writer` was reported (the sink is not consulted: a report without a sink counts).
  bool reported(const Guid& writer) const;

 private:
  mutable std::mutex mutex_;
  std::set<Guid> reported_;
  std::mutex sink_mutex_;  // delivery, outside mutex_
  Sink sink_;
};

}  // namespace tsmpc::dds
