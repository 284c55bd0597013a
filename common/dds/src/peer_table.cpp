#include <tsmpc/dds/peer_table.hpp>

#include <algorithm>

namespace tsmpc::dds {

void PeerTable::participant_seen(const GuidPrefix& p, const std::string& name, const std::vector<uint8_t>& user_data) {
  std::lock_guard lock(mutex_);
  Peer& r = peers_[p];
  r.name = name;
  r.announced = admission::decode(user_data);
  r.alive = true;
  epoch_.fetch_add(1, std::memory_order_acq_rel);
}

void PeerTable::participant_gone(const GuidPrefix& p, const std::string& name) {
  std::lock_guard lock(mutex_);
  Peer& r = peers_[p];
  r.name = name;
  r.alive = false;  // the entry stays for the names in reports
  epoch_.fetch_add(1, std::memory_order_acq_rel);
}

void PeerTable::writer_seen(const Guid& w, std::vector<std::string> partitions) {
  std::lock_guard lock(mutex_);
  partitions_[w] = std::move(partitions);
}

void PeerTable::writer_gone(const Guid& w) {
  std::lock_guard lock(mutex_);
  partitions_.erase(w);
}

std::optional<PeerTable::Peer> PeerTable::peer(const GuidPrefix& p) const {
  return with_peer(p, [](const Peer* r) { return r ? std::optional<Peer>(*r) : std::nullopt; });
}

bool PeerTable::alive(const GuidPrefix& p) const {
  return with_peer(p, [](const Peer* r) { return r && r->alive; });
}

std::optional<admission::Announcement> PeerTable::announced(const GuidPrefix& p) const {
  return with_peer(p, [](const Peer* r) { return r ? r->announced : std::nullopt; });
}

std::optional<bool> PeerTable::writes_in(const Guid& w, const std::string& partition) const {
  std::lock_guard lock(mutex_);
  const auto it = partitions_.find(w);
  if (it == partitions_.end()) return std::nullopt;
  return std::find(it->second.begin(), it->second.end(), partition) != it->second.end();
}

std::vector<std::pair<GuidPrefix, admission::Announcement>> PeerTable::announced_peers() const {
  std::lock_guard lock(mutex_);
  std::vector<std::pair<GuidPrefix, admission::Announcement>> out;
  for (const auto& [p, r] : peers_)
    if (r.alive && r.announced) out.emplace_back(p, *r.announced);
  return out;
}

}  // namespace tsmpc::dds
