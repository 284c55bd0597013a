#include <tsmpc/dds/entities.hpp>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <sstream>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/common/InstanceHandle.h>

#include "loop/reporter.hpp"  // worth_logging (header only)

namespace tsmpc::dds {

void ParticipantDeleter::operator()(fdds::DomainParticipant* p) const noexcept {
  if (!p) return;
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
}

// What discovery tells about the remote side: each participant's announcement (USER_DATA) and
// liveness, and in the secure mode each writer's partitions. Participant discovery precedes
// endpoint discovery and matching, so a sample's writer is always known here before the sample.
class Participant::DiscoveryTracker : public fdds::DomainParticipantListener {
 public:
  using Guid = eprosima::fastrtps::rtps::GUID_t;
  struct Remote {
    std::optional<admission::Announcement> announced;
    std::string name;
    bool alive = true;
  };

  explicit DiscoveryTracker(std::string deployment) : deployment_(std::move(deployment)) {}

  void on_participant_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERY_STATUS;
    std::lock_guard lock(mutex_);
    Remote& r = remotes_[info.info.m_guid.guidPrefix];
    r.name = info.info.m_participantName.to_string();
    if (info.status == S::DISCOVERED_PARTICIPANT || info.status == S::CHANGED_QOS_PARTICIPANT) {
      const auto& ud = info.info.m_userData;
      r.announced = admission::decode(std::vector<uint8_t>(ud.begin(), ud.end()));
      r.alive = true;
    } else {
      r.alive = false;  // removed, dropped or ignored; the entry stays for the names in reports
    }
    ++epoch_;
  }

  void on_publisher_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERY_STATUS;
    const Guid guid = info.info.guid();
    const std::string topic = info.info.topicName().to_string();
    std::optional<Intrusion> intrusion;
    {
      std::lock_guard lock(mutex_);
      if (info.status == S::REMOVED_WRITER) {
        partitions_.erase(guid);
        return;
      }
      std::vector<std::string> names;
      for (const auto& n : info.info.m_qos.m_partition.names()) names.push_back(n);
      partitions_[guid] = std::move(names);
      if (!watched_.count(topic)) return;
      const auto it = remotes_.find(guid.guidPrefix);
      const std::optional<admission::Announcement> announced =
          it != remotes_.end() ? it->second.announced : std::nullopt;
      const auto v = admission::judge(topic, 0, announced, deployment_);
      if (v != admission::Verdict::admitted) intrusion = report_locked(topic, guid, v);
    }
    if (intrusion) deliver(*intrusion);
  }

  // nullopt: discovery has not reported this writer (yet).
  std::optional<bool> writes_in(const Guid& guid, const std::string& partition) {
    std::lock_guard lock(mutex_);
    auto it = partitions_.find(guid);
    if (it == partitions_.end()) return std::nullopt;
    return std::find(it->second.begin(), it->second.end(), partition) != it->second.end();
  }

  admission::Verdict admit(const std::string& topic, const Guid& writer, int region, std::optional<GuidPrefix>& bound) {
    std::optional<Intrusion> intrusion;
    admission::Verdict v;
    {
      std::lock_guard lock(mutex_);
      // A writer of this participant is the process itself: always obeyed.
      if (writer.guidPrefix == own_prefix_) return admission::Verdict::admitted;
      const auto it = remotes_.find(writer.guidPrefix);
      const std::optional<admission::Announcement> announced =
          it != remotes_.end() ? it->second.announced : std::nullopt;
      v = admission::judge(topic, region, announced, deployment_);
      if (v == admission::Verdict::admitted && bound && *bound != writer.guidPrefix) {
        const auto b = remotes_.find(*bound);
        if (b != remotes_.end() && b->second.alive)
          v = admission::Verdict::not_bound;
        else
          bound = writer.guidPrefix;  // the bound participant left: its successor takes over
      }
      if (v != admission::Verdict::admitted) intrusion = report_locked(topic, writer, v);
    }
    if (intrusion) deliver(*intrusion);
    return v;
  }

  void watch(const std::string& topic) {
    std::lock_guard lock(mutex_);
    watched_.insert(topic);
  }
  void set_sink(std::function<void(const Intrusion&)> sink) {
    std::lock_guard lock(sink_mutex_);
    sink_ = std::move(sink);
  }
  void set_own(const GuidPrefix& prefix) {
    std::lock_guard lock(mutex_);
    own_prefix_ = prefix;
  }
  uint64_t epoch() const { return epoch_.load(std::memory_order_acquire); }
  bool alive(const GuidPrefix& p) const {
    std::lock_guard lock(mutex_);
    const auto it = remotes_.find(p);
    return p == own_prefix_ || (it != remotes_.end() && it->second.alive);
  }
  std::optional<admission::Announcement> announced(const GuidPrefix& p) const {
    std::lock_guard lock(mutex_);
    const auto it = remotes_.find(p);
    return it != remotes_.end() ? it->second.announced : std::nullopt;
  }
  std::vector<std::pair<GuidPrefix, admission::Announcement>> announced_peers() const {
    std::lock_guard lock(mutex_);
    std::vector<std::pair<GuidPrefix, admission::Announcement>> out;
    for (const auto& [p, r] : remotes_)
      if (r.alive && r.announced) out.emplace_back(p, *r.announced);
    return out;
  }

 private:
  // Once per writer: the intrusion to deliver, or nullopt when it was reported already.
  std::optional<Intrusion> report_locked(const std::string& topic, const Guid& writer, admission::Verdict v) {
    if (!reported_.insert(writer).second) return std::nullopt;
    Intrusion i;
    i.topic = topic;
    std::ostringstream g;
    g << writer;
    i.writer = g.str();
    const auto it = remotes_.find(writer.guidPrefix);
    if (it != remotes_.end()) {
      i.participant = it->second.name;
      if (it->second.announced)
        i.announced = "service=" + it->second.announced->service + " deployment=" + it->second.announced->deployment;
    }
    if (i.announced.empty()) i.announced = "none";
    i.verdict = v;
    return i;
  }
  void deliver(const Intrusion& i) {
    std::lock_guard lock(sink_mutex_);
    if (sink_) sink_(i);
  }

  const std::string deployment_;
  mutable std::mutex mutex_;
  std::map<GuidPrefix, Remote> remotes_;
  std::map<Guid, std::vector<std::string>> partitions_;
  std::set<std::string> watched_;
  std::set<Guid> reported_;
  GuidPrefix own_prefix_;
  std::atomic<uint64_t> epoch_{1};
  std::mutex sink_mutex_;
  std::function<void(const Intrusion&)> sink_;
};

std::string Intrusion::text() const {
  return "writer " + writer + " of participant '" + participant + "' (announced: " + announced + ") on " + topic +
         ": " + admission::to_string(verdict) + "; its samples are not acted on";
}

admission::Verdict Participant::admit(const std::string& topic, const fdds::InstanceHandle_t& writer, int region,
                                      std::optional<GuidPrefix>& bound) {
  return tracker_->admit(topic, eprosima::fastrtps::rtps::iHandle2GUID(writer), region, bound);
}
void Participant::watch(const std::string& topic) { tracker_->watch(topic); }
void Participant::set_intrusion_sink(std::function<void(const Intrusion&)> sink) { tracker_->set_sink(std::move(sink)); }
uint64_t Participant::discovery_epoch() const { return tracker_->epoch(); }
bool Participant::alive(const GuidPrefix& p) const { return tracker_->alive(p); }
std::optional<admission::Announcement> Participant::announced_by(const fdds::InstanceHandle_t& writer) const {
  const auto prefix = eprosima::fastrtps::rtps::iHandle2GUID(writer).guidPrefix;
  if (participant_ && prefix == participant_->guid().guidPrefix) return announcement_;
  return tracker_->announced(prefix);
}
int Participant::in_deployment(const std::vector<GuidPrefix>& peers) const {
  int n = 0;
  for (const auto& prefix : peers) {
    if (participant_ && prefix == participant_->guid().guidPrefix) {
      ++n;
      continue;
    }
    const auto a = tracker_->announced(prefix);
    if (a && a->deployment == announcement_.deployment && !admission::is_observer(a->service)) ++n;
  }
  return n;
}

void MatchedReaders::on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& st) {
  std::lock_guard lock(mutex_);
  if (st.current_count_change > 0) readers_.insert(st.last_subscription_handle);
  if (st.current_count_change < 0) readers_.erase(st.last_subscription_handle);
}

std::vector<GuidPrefix> MatchedReaders::participants() const {
  std::lock_guard lock(mutex_);
  std::vector<GuidPrefix> out;
  for (const auto& h : readers_) out.push_back(eprosima::fastrtps::rtps::iHandle2GUID(h).guidPrefix);
  return out;
}

std::vector<std::pair<GuidPrefix, admission::Announcement>> Participant::announced_peers() const {
  return tracker_->announced_peers();
}

fdds::Publisher* Participant::publisher_for(const std::string& topic_name) {
  if (!security_ || topic_name != topic::local_control) return publisher_;
  std::lock_guard lock(mutex_);
  if (!partition_publisher_) {
    fdds::PublisherQos q = fdds::PUBLISHER_QOS_DEFAULT;
    const std::string part = security::local_control_partition(security_->identity);
    if (!part.empty()) q.partition().push_back(part.c_str());
    partition_publisher_ = participant_->create_publisher(q);
    if (!partition_publisher_) throw DdsError("cannot create the LocalControl publisher (partition " + part + ")");
  }
  return partition_publisher_;
}

fdds::Subscriber* Participant::subscriber_for(const std::string& topic_name) {
  if (!security_ || topic_name != topic::local_control) return subscriber_;
  std::lock_guard lock(mutex_);
  if (!partition_subscriber_) {
    fdds::SubscriberQos q = fdds::SUBSCRIBER_QOS_DEFAULT;
    for (const auto& p : security::local_control_reader_partitions()) q.partition().push_back(p.c_str());
    partition_subscriber_ = participant_->create_subscriber(q);
    if (!partition_subscriber_) throw DdsError("cannot create the LocalControl subscriber (partitions region-*)");
  }
  return partition_subscriber_;
}

bool Participant::local_control_allowed(const fdds::InstanceHandle_t& writer, int region) {
  if (!security_) return true;
  const auto guid = eprosima::fastrtps::rtps::iHandle2GUID(writer);
  const auto in = tracker_->writes_in(guid, security::region_partition(region));
  if (in.value_or(false)) return true;
  // Fast DDS 2.9 can deliver a matched writer's first samples before it reports the writer to the
  // participant listener: its partition is unknown then, and the admission that follows in
  // Reader::take decides (its authenticated participant must announce mpc-worker-<region>).
  if (!in) {
    ++partition_unknown_;
    return true;
  }
  const uint64_t n = ++partition_refusals_;
  if (tsmpc::loop::worth_logging(n))
    std::fprintf(stderr,
                 "tsmpc dds security: refused a LocalControl sample for region %d: its writer does not publish in "
                 "partition %s [%llu refused]\n",
                 region, security::region_partition(region).c_str(), static_cast<unsigned long long>(n));
  return false;
}

std::shared_ptr<Participant> Participant::create(int domain, const std::string& name,
                                                 const qos::ParticipantSettings& settings) {
  if (domain < 0 || domain > 232) throw DdsError("domain id " + std::to_string(domain) + " out of range 0..232");
  auto self = std::make_shared<Participant>(Key{});
  self->domain_ = domain;
  self->security_ = security::from_env(name);
  self->announcement_ = admission::own(name);
  const fdds::DomainParticipantQos pq = qos::participant(name, settings);  // adds the security properties
  if (const auto why = qos::network_exposure(pq)) {
    self->exposure_ = *why;
    if (!self->security_ && !qos::insecure_network_allowed()) {
      const char* f = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE");
      throw NetworkExposureError("participant '" + name + "': the transport profile " + (f ? std::string(f) : "(none)") +
                                 " exposes it to the network (" + *why +
                                 "); run with DDS Security (TSMPC_SECURITY_DIR, docs/security.md) or accept the "
                                 "exposure with --insecure-network / TSMPC_INSECURE_NETWORK=1");
    }
  }
  self->tracker_ = std::make_unique<DiscoveryTracker>(self->announcement_.deployment);
  self->participant_.reset(fdds::DomainParticipantFactory::get_instance()->create_participant(
      static_cast<fdds::DomainId_t>(domain), pq, self->tracker_.get(), fdds::StatusMask::none()));
  if (!self->participant_ && self->security_) throw DdsError(security::creation_failure(*self->security_, domain));
  if (!self->participant_) throw DdsError("cannot create participant on domain " + std::to_string(domain));
  self->tracker_->set_own(self->participant_->guid().guidPrefix);
  self->publisher_ = self->participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  self->subscriber_ = self->participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (!self->publisher_ || !self->subscriber_) throw DdsError("cannot create publisher/subscriber");
  return self;
}

Participant::Participant(Key) {}
Participant::~Participant() = default;  // ParticipantHandle's deleter deletes everything contained

Waiter::~Waiter() {
  for (auto* c : attached_) ws_.detach_condition(*c);
}

void Waiter::attach(fdds::Condition& c) {
  ws_.attach_condition(c);
  attached_.push_back(&c);
}

std::vector<fdds::Condition*> Waiter::wait(std::chrono::nanoseconds timeout) {
  fdds::ConditionSeq active;
  if (timeout.count() < 0) timeout = std::chrono::nanoseconds(0);
  ws_.wait(active, qos::to_duration(timeout));
  return {active.begin(), active.end()};
}

void consume_matched_status(fdds::Condition& c) {
  auto* sc = dynamic_cast<fdds::StatusCondition*>(&c);
  if (!sc) return;
  fdds::Entity* e = sc->get_entity();
  const fdds::StatusMask changed = e->get_status_changes();
  if (auto* w = dynamic_cast<fdds::DataWriter*>(e); w && changed.is_active(fdds::StatusMask::publication_matched())) {
    fdds::PublicationMatchedStatus st;
    w->get_publication_matched_status(st);
  } else if (auto* r = dynamic_cast<fdds::DataReader*>(e);
             r && changed.is_active(fdds::StatusMask::subscription_matched())) {
    fdds::SubscriptionMatchedStatus st;
    r->get_subscription_matched_status(st);
  }
}

std::vector<fdds::Condition*> Waiter::wait_forever() {
  fdds::ConditionSeq active;
  ws_.wait(active, eprosima::fastrtps::c_TimeInfinite);
  return {active.begin(), active.end()};
}

}  // namespace tsmpc::dds
