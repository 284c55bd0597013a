#include <tsmpc/dds/admission_gate.hpp>

namespace tsmpc::dds::admission {

Gate::Gate(const PeerTable& peers, IntrusionLog& intrusions, Announcement own)
    : peers_(peers), intrusions_(intrusions), own_(std::move(own)) {}

void Gate::set_own_prefix(const GuidPrefix& p) {
  own_prefix_ = p;
  own_set_.store(true, std::memory_order_release);
}

bool Gate::is_own(const GuidPrefix& p) const { return own_set_.load(std::memory_order_acquire) && p == own_prefix_; }

void Gate::watch(const std::string& topic) {
  std::lock_guard lock(watched_mutex_);
  watched_.insert(topic);
}

void Gate::writer_discovered(const std::string& topic, const Guid& writer) {
  {
    std::lock_guard lock(watched_mutex_);
    if (!watched_.count(topic)) return;
  }
  if (is_own(writer.guidPrefix)) return;
  const Verdict v = peers_.with_peer(writer.guidPrefix, [&](const PeerTable::Peer* r) {
    return judge(topic, 0, r ? r->announced : std::nullopt, own_.deployment, regions_);
  });
  if (v != Verdict::admitted) report(topic, writer, v);
}

Verdict Gate::admit(const std::string& topic, const Guid& writer, int region, std::optional<GuidPrefix>& bound) {
  // A writer of this participant is the process itself: always obeyed.
  if (is_own(writer.guidPrefix)) return Verdict::admitted;
  static const std::optional<Announcement> kNone;
  Verdict v = peers_.with_peer(writer.guidPrefix, [&](const PeerTable::Peer* r) {
    return judge(topic, region, r ? r->announced : kNone, own_.deployment, regions_);
  });
  if (v == Verdict::admitted && bound && *bound != writer.guidPrefix) {
    if (peers_.alive(*bound))
      v = Verdict::not_bound;
    else
      bound = writer.guidPrefix;  // the bound participant left: its successor takes over
  }
  if (v != Verdict::admitted) report(topic, writer, v);
  return v;
}

void Gate::report(const std::string& topic, const Guid& writer, Verdict v) {
  if (intrusions_.reported(writer)) return;  // once per writer; nothing built for its next samples
  const Intrusion i =
      peers_.with_peer(writer.guidPrefix, [&](const PeerTable::Peer* r) { return Intrusion::of(topic, writer, r, v); });
  intrusions_.report(i, writer);
}

std::optional<Announcement> Gate::announced_by(const GuidPrefix& p) const {
  if (is_own(p)) return own_;
  return peers_.announced(p);
}

bool Gate::announced_as(const GuidPrefix& p, const std::string& service) const {
  if (is_own(p)) return own_.service == service;
  return peers_.with_peer(p, [&](const PeerTable::Peer* r) {
    return r && r->announced && r->announced->service == service && r->announced->deployment == own_.deployment;
  });
}

int Gate::in_deployment(const std::vector<GuidPrefix>& peers) const {
  int n = 0;
  for (const auto& p : peers) {
    if (is_own(p)) {
      ++n;
      continue;
    }
    n += peers_.with_peer(p, [&](const PeerTable::Peer* r) {
      return r && r->announced && r->announced->deployment == own_.deployment && !is_observer(r->announced->service);
    });
  }
  return n;
}

}  // namespace tsmpc::dds::admission
