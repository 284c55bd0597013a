#pragma once
// What discovery reported about the other participants: each one's announcement (USER_DATA, see
// admission.hpp) and liveness, and each remote writer's partitions. Written by the participant's
// listener on the middleware's threads, read by admission on the readers' taking threads. No DDS
// entity in it: the discovery listener (entities.cpp) feeds it.
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <fastdds/rtps/common/Guid.h>

#include <tsmpc/dds/admission.hpp>

namespace tsmpc::dds {

using GuidPrefix = eprosima::fastrtps::rtps::GuidPrefix_t;
using Guid = eprosima::fastrtps::rtps::GUID_t;

class PeerTable {
 public:
  struct Peer {
    std::optional<admission::Announcement> announced;  ///< nullopt: it announced nothing tsmpc
    std::string name;                                   ///< its participant name as discovered
    bool alive = true;                                  ///< false once it left (kept for the names in reports)
  };

  // A participant discovered or whose QoS changed: its name and USER_DATA.
  void participant_seen(const GuidPrefix& p, const std::string& name, const std::vector<uint8_t>& user_data);
  // A participant removed, dropped or ignored.
  void participant_gone(const GuidPrefix& p, const std::string& name);
  // A remote writer discovered (with its partitions) or removed.
  void writer_seen(const Guid& w, std::vector<std::string> partitions);
  void writer_gone(const Guid& w);

  // f(const Peer*) under the table's lock (nullptr: never discovered); what it returns. For the
  // readers' path: nothing is copied. f must not call back into the table.
  template <class F>
  auto with_peer(const GuidPrefix& p, F f) const {
    std::lock_guard lock(mutex_);
    const auto it = peers_.find(p);
    return f(it != peers_.end() ? &it->second : nullptr);
  }
  std::optional<Peer> peer(const GuidPrefix& p) const;
  bool alive(const GuidPrefix& p) const;
  std::optional<admission::Announcement> announced(const GuidPrefix& p) const;
  // Whether writer w publishes in `partition`; nullopt when discovery has not reported w (yet).
  std::optional<bool> writes_in(const Guid& w, const std::string& partition) const;
  // The live participants that announced a tsmpc service.
  std::vector<std::pair<GuidPrefix, admission::Announcement>> announced_peers() const;
  // Changes whenever a participant appears, changes or leaves (readers cache verdicts on it).
  uint64_t epoch() const { return epoch_.load(std::memory_order_acquire); }

 private:
  mutable std::mutex mutex_;
  std::map<GuidPrefix, Peer> peers_;
  std::map<Guid, std::vector<std::string>> partitions_;
  std::atomic<uint64_t> epoch_{1};
};

}  // namespace tsmpc::dds
