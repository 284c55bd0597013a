#include <tsmpc/dds/entities.hpp>

#include <cstdlib>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/common/InstanceHandle.h>


namespace tsmpc::dds {

void ParticipantDeleter::operator()(fdds::DomainParticipant* p) const noexcept {
  if (!p) return;
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
}

// Discovery's reports, into the participant's parts: each remote participant's announcement and
// liveness, each remote writer's partitions (PeerTable), and a writer on a topic this participant
// reads judged at discovery (admission::Gate). Participant discovery precedes endpoint discovery
// and matching, so a sample's writer is known here before the sample.
class Participant::DiscoveryListener : public fdds::DomainParticipantListener {
 public:
  DiscoveryListener(PeerTable& peers, admission::Gate& gate) : peers_(peers), gate_(gate) {}

  void on_participant_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERY_STATUS;
    const auto& prefix = info.info.m_guid.guidPrefix;
    const std::string name = info.info.m_participantName.to_string();
    if (info.status == S::DISCOVERED_PARTICIPANT || info.status == S::CHANGED_QOS_PARTICIPANT) {
      const auto& ud = info.info.m_userData;
      peers_.participant_seen(prefix, name, std::vector<uint8_t>(ud.begin(), ud.end()));
    } else {
      peers_.participant_gone(prefix, name);  // removed, dropped or ignored
    }
  }

  void on_publisher_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERY_STATUS;
    const Guid guid = info.info.guid();
    if (info.status == S::REMOVED_WRITER) {
      peers_.writer_gone(guid);
      return;
    }
    std::vector<std::string> names;
    for (const auto& n : info.info.m_qos.m_partition.names()) names.push_back(n);
    peers_.writer_seen(guid, std::move(names));
    gate_.writer_discovered(info.info.topicName().to_string(), guid);
  }

 private:
  PeerTable& peers_;
  admission::Gate& gate_;
};

// Each call is one reader matched or gone, and a reader's calls alternate: the reader is added
// when absent and removed when present. current_count_change cannot say which: Fast DDS 2.9.1
// updates the status and calls this listener on a discovery thread without the writer's lock
// (DataWriterImpl::update_publication_matched_status), while a start-up wait reads (and resets)
// the same status on the service thread (consume_matched_status), so a match can arrive here with
// a change of 0. Counting by the change lost that reader: a plant waited out its start-up with
// every service READY and "state readers 5/6".
void MatchedReaders::on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& st) {
  std::lock_guard lock(mutex_);
  if (!readers_.insert(st.last_subscription_handle).second) readers_.erase(st.last_subscription_handle);
}

std::vector<GuidPrefix> MatchedReaders::participants() const {
  std::lock_guard lock(mutex_);
  std::vector<GuidPrefix> out;
  for (const auto& h : readers_) out.push_back(eprosima::fastrtps::rtps::iHandle2GUID(h).guidPrefix);
  return out;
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
    // Exactly the partitions granted (init.sh --regions V): Fast DDS refuses a reader asking for more.
    if (regions_ <= 0)
      throw DdsError("a secure LocalControl reader subscribes to its deployment's region partitions: "
                     "the participant's settings name no number of regions (ParticipantSettings::regions)");
    fdds::SubscriberQos q = fdds::SUBSCRIBER_QOS_DEFAULT;
    for (const auto& p : security::local_control_reader_partitions(regions_)) q.partition().push_back(p.c_str());
    partition_subscriber_ = participant_->create_subscriber(q);
    if (!partition_subscriber_) throw DdsError("cannot create the LocalControl subscriber (partitions region-*)");
  }
  return partition_subscriber_;
}

std::shared_ptr<Participant> Participant::create(int domain, const std::string& name,
                                                 const qos::ParticipantSettings& settings) {
  if (domain < 0 || domain > 232) throw DdsError("domain id " + std::to_string(domain) + " out of range 0..232");
  auto self = std::make_shared<Participant>(Key{}, admission::own(name, settings.trust.deployment));
  self->domain_ = domain;
  self->regions_ = settings.regions;
  self->gate_.set_regions(settings.regions);
  self->security_ = security::settings_for(settings.trust.security_dir, settings.trust.security_identity, name);
  const fdds::DomainParticipantQos pq = qos::participant(name, settings);  // adds the security properties
  if (const auto why = qos::network_exposure(pq)) {
    self->exposure_ = *why;
    if (!self->security_ && !settings.trust.insecure_network) {
      // Fast DDS itself loads this file (the participant QoS came from it): named for the user.
      const char* f = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE");
      throw NetworkExposureError("participant '" + name + "': the transport profile " + (f ? std::string(f) : "(none)") +
                                 " exposes it to the network (" + *why +
                                 "); run with DDS Security (--security-dir / TSMPC_SECURITY_DIR, docs/security.md) or "
                                 "accept the exposure with --insecure-network / TSMPC_INSECURE_NETWORK=1");
    }
  }
  self->listener_ = std::make_unique<DiscoveryListener>(self->peers_, self->gate_);
  self->participant_.reset(fdds::DomainParticipantFactory::get_instance()->create_participant(
      static_cast<fdds::DomainId_t>(domain), pq, self->listener_.get(), fdds::StatusMask::none()));
  if (!self->participant_ && self->security_) throw DdsError(security::creation_failure(*self->security_, domain));
  if (!self->participant_) throw DdsError("cannot create participant on domain " + std::to_string(domain));
  self->gate_.set_own_prefix(self->participant_->guid().guidPrefix);
  self->publisher_ = self->participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  self->subscriber_ = self->participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (!self->publisher_ || !self->subscriber_) throw DdsError("cannot create publisher/subscriber");
  return self;
}

Participant::Participant(Key, admission::Announcement own)
    : gate_(peers_, intrusions_, std::move(own)), partitions_(peers_) {}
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
