#pragma once
// What starts and stops a run, read from the RunEvent topic: the services' READY and the plant's
// STOP. An event counts only from the participant that announced, in this deployment, the
// service the event names as its source (admission.hpp): a READY for "blender" written by any
// other participant starts nothing and a STOP from anyone but the plant stops nothing; they are
// counted, never acted on (the recorder records them as what they are). One watcher for the
// services' start-up waits and tsmpc-replay's --wait-for.
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <tsmpc/dds/entities.hpp>

namespace tsmpc::dds {

class EventWatcher {
 public:
  explicit EventWatcher(ParticipantPtr p);

  // Takes what arrived. Returns whether the plant's stop was seen. Not on the per-step path
  // (start-up waits and the services' idle wake-ups).
  bool poll();
  bool stopped() const { return stopped_; }
  // Whether `service` is READY: a READY event of it came from its own participant.
  bool ready(const std::string& service) const { return ready_from_.count(service) > 0; }
  // The names of `services` not READY yet, each after a space ("" when all are).
  std::string missing(const std::vector<std::string>& services) const;
  // The participant that wrote `service`'s first READY (binds the plant to the blender).
  std::optional<GuidPrefix> ready_participant(const std::string& service) const;
  // The LocalControl writers `service` reported its reader released (writer_lost events, their
  // `writer` GUIDs): the blender's lockstep resend waits for the recorder's (BlendScheduler).
  const std::set<std::string>& released(const std::string& service) const;
  // READY, STOP and writer_lost events whose writer's participant did not announce their source: not counted.
  uint64_t unannounced() const { return unannounced_; }
  fdds::StatusCondition& condition() { return reader_.condition(); }

 private:
  ParticipantPtr p_;
  Reader<msg::RunEvent> reader_;
  std::map<std::string, GuidPrefix> ready_from_;
  std::map<std::string, std::set<std::string>> released_;
  uint64_t unannounced_ = 0;
  bool stopped_ = false;
};

}  // namespace tsmpc::dds
