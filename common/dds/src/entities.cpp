#include <tsmpc/dds/entities.hpp>


namespace tsmpc::dds {

void ParticipantDeleter::operator()(fdds::DomainParticipant* p) const noexcept {
  if (!p) return;
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
}

std::shared_ptr<Participant> Participant::create(int domain, const std::string& name,
                                                 const qos::ParticipantTiming& timing) {
  if (domain < 0 || domain > 232) throw DdsError("domain id " + std::to_string(domain) + " out of range 0..232");
  auto self = std::make_shared<Participant>(Key{});
  self->domain_ = domain;
  self->participant_.reset(fdds::DomainParticipantFactory::get_instance()->create_participant(
      static_cast<fdds::DomainId_t>(domain), qos::participant(name, timing)));
  if (!self->participant_) throw DdsError("cannot create participant on domain " + std::to_string(domain));
  self->publisher_ = self->participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  self->subscriber_ = self->participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (!self->publisher_ || !self->subscriber_) throw DdsError("cannot create publisher/subscriber");
  return self;
}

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
