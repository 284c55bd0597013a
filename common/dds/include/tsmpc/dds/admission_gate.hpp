#pragma once
// Admission (admission.hpp) for one participant: the verdict on each sample of a loop topic from
// what discovery reported about its writer's participant (PeerTable), the binding of a reader to
// one participant, the reports of writers not admitted (IntrusionLog), and which matched readers
// belong to this deployment. No DDS entity in it.
#include <atomic>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <tsmpc/dds/admission.hpp>
#include <tsmpc/dds/intrusions.hpp>
#include <tsmpc/dds/peer_table.hpp>

namespace tsmpc::dds::admission {

class Gate {
 public:
  // `own`: this participant's announcement (its deployment is the one obeyed).
  Gate(const PeerTable& peers, IntrusionLog& intrusions, Announcement own);
  // This participant's GUID prefix, once it exists: its own writers are always admitted.
  void set_own_prefix(const GuidPrefix& p);
  // The deployment's regions (its model's vertices; 0, unknown: the most), before any discovery.
  void set_regions(int regions) { regions_ = regions > 0 ? regions : deploy::kMaxRegions; }
  bool is_own(const GuidPrefix& p) const;
  const Announcement& own() const { return own_; }

  // Readers of loop topics register their topic; a remote writer discovered on a watched topic
  // whose participant is not admitted is reported then, before it writes anything.
  void watch(const std::string& topic);
  void writer_discovered(const std::string& topic, const Guid& writer);

  // The verdict on a sample of `topic` (region: LocalControl's key) from `writer`; `bound`: the
  // participant the reader is bound to, kept while it is alive and replaced by the admitted
  // writer's once it left. A writer not admitted is reported once.
  Verdict admit(const std::string& topic, const Guid& writer, int region, std::optional<GuidPrefix>& bound);

  // What the participant `p` announced (this participant's own announcement for its own prefix);
  // nullopt when it announced nothing tsmpc or is unknown.
  std::optional<Announcement> announced_by(const GuidPrefix& p) const;
  // True when `p` announced `service` in this participant's deployment.
  bool announced_as(const GuidPrefix& p, const std::string& service) const;
  // How many of `peers` are this participant or announced a tsmpc service of its deployment
  // (observers, is_observer, excepted): what a start-up counts.
  int in_deployment(const std::vector<GuidPrefix>& peers) const;

 private:
  void report(const std::string& topic, const Guid& writer, Verdict v);

  const PeerTable& peers_;
  IntrusionLog& intrusions_;
  const Announcement own_;
  int regions_ = deploy::kMaxRegions;
  GuidPrefix own_prefix_;
  std::atomic<bool> own_set_{false};  // own_prefix_ is written once, before this is set
  mutable std::mutex watched_mutex_;
  std::set<std::string> watched_;
};

}  // namespace tsmpc::dds::admission
