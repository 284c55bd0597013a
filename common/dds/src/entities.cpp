#include <tsmpc/dds/entities.hpp>

#include <algorithm>
#include <cstdio>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/common/InstanceHandle.h>

namespace tsmpc::dds {

void ParticipantDeleter::operator()(fdds::DomainParticipant* p) const noexcept {
  if (!p) return;
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
}

// Secure mode: which partitions each discovered remote writer publishes in (from discovery; a
// writer is always discovered before it is matched, hence before any of its samples arrives).
class Participant::PartitionTracker : public fdds::DomainParticipantListener {
 public:
  void on_publisher_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERY_STATUS;
    std::lock_guard lock(mutex_);
    const auto& guid = info.info.guid();
    if (info.status == S::REMOVED_WRITER) {
      partitions_.erase(guid);
      return;
    }
    std::vector<std::string> names;
    for (const auto& n : info.info.m_qos.m_partition.names()) names.push_back(n);
    partitions_[guid] = std::move(names);
  }
  bool writes_in(const eprosima::fastrtps::rtps::GUID_t& guid, const std::string& partition) {
    std::lock_guard lock(mutex_);
    auto it = partitions_.find(guid);
    return it != partitions_.end() && std::find(it->second.begin(), it->second.end(), partition) != it->second.end();
  }

 private:
  std::mutex mutex_;
  std::map<eprosima::fastrtps::rtps::GUID_t, std::vector<std::string>> partitions_;
};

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
  if (!security_ || !tracker_) return true;
  const auto guid = eprosima::fastrtps::rtps::iHandle2GUID(writer);
  if (tracker_->writes_in(guid, security::region_partition(region))) return true;
  const uint64_t n = ++partition_refusals_;
  if (n <= 20 || n % 1000 == 0)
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
  const fdds::DomainParticipantQos pq = qos::participant(name, settings);  // adds the security properties
  if (self->security_) self->tracker_ = std::make_unique<PartitionTracker>();
  self->participant_.reset(fdds::DomainParticipantFactory::get_instance()->create_participant(
      static_cast<fdds::DomainId_t>(domain), pq, self->tracker_.get(), fdds::StatusMask::none()));
  if (!self->participant_ && self->security_) throw DdsError(security::creation_failure(*self->security_, domain));
  if (!self->participant_) throw DdsError("cannot create participant on domain " + std::to_string(domain));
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

std::vector<fdds::Condition*> Waiter::wait_forever() {
  fdds::ConditionSeq active;
  ws_.wait(active, eprosima::fastrtps::c_TimeInfinite);
  return {active.begin(), active.end()};
}

}  // namespace tsmpc::dds
