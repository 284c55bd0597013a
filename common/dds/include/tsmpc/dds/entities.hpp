#pragma once
// RAII for DDS entities. A Participant owns the DomainParticipant, one Publisher, one Subscriber
// and the topics; Writer/Reader hold a shared_ptr to it, so the participant outlives every
// endpoint whatever the destruction order in a service, and its destructor calls
// delete_contained_entities() then delete_participant(). No raw new/delete anywhere.
#include <chrono>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <fastdds/dds/core/condition/GuardCondition.hpp>
#include <fastdds/dds/core/condition/StatusCondition.hpp>
#include <fastdds/dds/core/condition/WaitSet.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <fastdds/dds/common/InstanceHandle.hpp>
#include <fastdds/rtps/common/Guid.h>
#include <fastdds/rtps/common/InstanceHandle.h>

#include <tsmpc/dds/admission.hpp>
#include <tsmpc/dds/admission_gate.hpp>
#include <tsmpc/dds/intrusions.hpp>
#include <tsmpc/dds/peer_table.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/region_partitions.hpp>
#include <tsmpc/dds/security.hpp>
#include <tsmpc/dds/topics.hpp>

namespace tsmpc::dds {

namespace fdds = eprosima::fastdds::dds;

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// A participant whose transports reach beyond this host, neither secure nor allowed by
// qos::TrustSettings::insecure_network (--insecure-network, TSMPC_INSECURE_NETWORK=1).
class NetworkExposureError : public DdsError {
 public:
  using DdsError::DdsError;
};

struct ParticipantDeleter {
  void operator()(fdds::DomainParticipant* p) const noexcept;
};
using ParticipantHandle = std::unique_ptr<fdds::DomainParticipant, ParticipantDeleter>;

// The entities: the DomainParticipant, its publisher and subscriber (and, in the secure mode, the
// partitioned ones of LocalControl), its topics. What the readers judge samples by is in parts of
// their own, fed by the participant's discovery listener: PeerTable (what discovery reported),
// admission::Gate (admission), IntrusionLog (writers not admitted, reported once),
// RegionPartitions (the secure mode's per-region LocalControl partitions).
class Participant {
 public:
  // domain: 0..232 (UDP port mapping limit). Throws NetworkExposureError for a participant
  // exposed to the network without DDS Security or settings.trust.insecure_network.
  static std::shared_ptr<Participant> create(int domain, const std::string& name,
                                             const qos::ParticipantSettings& settings = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  fdds::DomainParticipant* get() const { return participant_.get(); }
  fdds::Publisher* publisher() const { return publisher_; }
  fdds::Subscriber* subscriber() const { return subscriber_; }
  int domain() const { return domain_; }

  // DDS Security (security.hpp): the settings when secure, and the publisher/subscriber of a
  // topic (the default ones, except LocalControl in the secure mode: partition region-N for an
  // mpc-worker-N identity, region-1..4 for readers).
  const std::optional<security::Settings>& security() const { return security_; }
  fdds::Publisher* publisher_for(const std::string& topic_name);
  fdds::Subscriber* subscriber_for(const std::string& topic_name);
  // Secure mode: RegionPartitions::allowed for the writer of a LocalControl sample
  // (SampleInfo::publication_handle). Plain: true.
  bool local_control_allowed(const fdds::InstanceHandle_t& writer, int region) {
    return !security_ || partitions_.allowed(eprosima::fastrtps::rtps::iHandle2GUID(writer), region);
  }
  uint64_t partition_refusals() const { return partitions_.refusals(); }
  // Samples whose writer's partition discovery had not reported yet (left to admission).
  uint64_t partition_unknown() const { return partitions_.unknown(); }

  // The parts (see above).
  const PeerTable& peers() const { return peers_; }
  admission::Gate& admission() { return gate_; }
  const admission::Gate& admission() const { return gate_; }
  IntrusionLog& intrusions() { return intrusions_; }

  // admission::Gate::admit for the writer of a sample (SampleInfo::publication_handle).
  admission::Verdict admit(const std::string& topic, const fdds::InstanceHandle_t& writer, int region,
                           std::optional<GuidPrefix>& bound) {
    return gate_.admit(topic, eprosima::fastrtps::rtps::iHandle2GUID(writer), region, bound);
  }
  // Called once per foreign writer, from a middleware thread or a reader's taking thread:
  // must not block (ServiceContext queues it). Set it before creating readers.
  void set_intrusion_sink(IntrusionLog::Sink sink) { intrusions_.set_sink(std::move(sink)); }
  // Changes whenever a remote participant appears, changes or leaves (readers cache verdicts).
  uint64_t discovery_epoch() const { return peers_.epoch(); }
  bool alive(const GuidPrefix& p) const { return gate_.is_own(p) || peers_.alive(p); }
  // What the participant of `writer` announced (this participant's own announcement for its own
  // writers); nullopt when it announced nothing tsmpc or is unknown.
  std::optional<admission::Announcement> announced_by(const fdds::InstanceHandle_t& writer) const {
    return gate_.announced_by(eprosima::fastrtps::rtps::iHandle2GUID(writer).guidPrefix);
  }
  // True when the participant of `writer` announced `service` in this participant's deployment
  // (e.g. a RunEvent whose source it names really comes from that service).
  bool announced_as(const fdds::InstanceHandle_t& writer, const std::string& service) const {
    return gate_.announced_as(eprosima::fastrtps::rtps::iHandle2GUID(writer).guidPrefix, service);
  }
  int in_deployment(const std::vector<GuidPrefix>& peers) const { return gate_.in_deployment(peers); }
  // The live remote participants that announced themselves as tsmpc services.
  std::vector<std::pair<GuidPrefix, admission::Announcement>> announced_peers() const {
    return peers_.announced_peers();
  }
  const admission::Announcement& announcement() const { return gate_.own(); }
  // Why this participant's traffic can leave this host (qos::network_exposure); "" when it cannot.
  const std::string& exposure() const { return exposure_; }

  // Registers T's type (once) and creates/returns a topic of it: by default TypeTraits' topic,
  // or another one of the same type (RunEvent: run_event and run_diagnostic).
  template <class T>
  fdds::Topic* topic(const char* name = TypeTraits<T>::topic_name) {
    return topic_impl(name, [] { return fdds::TypeSupport(new typename TypeTraits<T>::PubSubType()); });
  }

 private:
  struct Key {};

 public:
  Participant(Key, admission::Announcement own);

 private:
  template <class F>
  fdds::Topic* topic_impl(const std::string& name, F make_type) {
    std::lock_guard lock(mutex_);
    if (auto it = topics_.find(name); it != topics_.end()) return it->second;
    fdds::TypeSupport type = make_type();
    if (type.register_type(participant_.get()) != ReturnCode_ok())
      throw DdsError("cannot register type " + type.get_type_name());
    fdds::Topic* t = participant_->create_topic(name, type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    if (!t) throw DdsError("cannot create topic " + name);
    topics_.emplace(name, t);
    return t;
  }
  static eprosima::fastrtps::types::ReturnCode_t ReturnCode_ok() {
    return eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK;
  }

  class DiscoveryListener;  // DomainParticipantListener: feeds peers_ and gate_
  std::optional<security::Settings> security_;
  std::string exposure_;
  // Declared before listener_ and participant_: they outlive both.
  PeerTable peers_;
  IntrusionLog intrusions_;
  admission::Gate gate_;
  RegionPartitions partitions_;
  std::unique_ptr<DiscoveryListener> listener_;  // declared before participant_: outlives it
  fdds::Publisher* partition_publisher_ = nullptr;    // secure LocalControl writer
  fdds::Subscriber* partition_subscriber_ = nullptr;  // secure LocalControl readers

  ParticipantHandle participant_;
  fdds::Publisher* publisher_ = nullptr;    // owned by participant_ (delete_contained_entities)
  fdds::Subscriber* subscriber_ = nullptr;  // owned by participant_
  std::map<std::string, fdds::Topic*> topics_;
  std::mutex mutex_;
  int domain_ = 0;
  int regions_ = 0;  // ParticipantSettings::regions: the secure LocalControl readers' partitions
};

using ParticipantPtr = std::shared_ptr<Participant>;

// A writer's listener: the readers it matched, one by one (Fast DDS 2.9 does not implement
// DataWriter::get_matched_subscriptions). Called on the middleware's discovery thread.
class MatchedReaders : public fdds::DataWriterListener {
 public:
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& st) override;
  // The participants of the readers matched now (one entry per reader).
  std::vector<GuidPrefix> participants() const;

 private:
  mutable std::mutex mutex_;
  std::set<fdds::InstanceHandle_t> readers_;
};

template <class T>
class Writer {
 public:
  Writer(ParticipantPtr p, const fdds::DataWriterQos& q, const char* topic_name = TypeTraits<T>::topic_name)
      : p_(std::move(p)), matches_(std::make_unique<MatchedReaders>()) {
    pub_ = p_->publisher_for(topic_name);
    w_ = pub_->create_datawriter(p_->topic<T>(topic_name), q, matches_.get(),
                                 fdds::StatusMask::publication_matched());
    if (!w_) throw DdsError(std::string("cannot create writer on ") + topic_name + " (inconsistent QoS?)");
  }
  ~Writer() {
    if (!w_) return;
    // Emptied under the writer's lock first: Fast DDS 2.9.1's deletion releases the history's
    // changes without it while the periodic heartbeat (due while a reader has not acknowledged
    // everything) walks that history and then loops for ever on a released change
    // (eProsima/Fast-DDS#4076, fixed after 2.9.1; Entities.DeletingAWriterWithUnacknowledgedSamplesNeverHangs).
    w_->clear_history(nullptr);
    pub_->delete_datawriter(w_);
  }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  bool write(const T& sample) { return w_->write(const_cast<T*>(&sample)); }
  int matched() const {
    fdds::PublicationMatchedStatus st;
    w_->get_publication_matched_status(st);
    return st.current_count;
  }
  // The matched readers whose participant is this one or announces this deployment (admission.hpp):
  // what a start-up waits for. A foreign reader matches too (DDS matches by topic and QoS), and
  // counting it could start a run before a reader of ours is matched on this side, which loses
  // a VOLATILE sample written meanwhile. An observer's (the bridge's) readers do not count either.
  int matched_in_deployment() const { return p_->in_deployment(matches_->participants()); }
  // The participants of the matched readers (one entry per reader), as the listener saw them.
  std::vector<GuidPrefix> matched_participants() const { return matches_->participants(); }
  // Waits (bounded) until every matched reliable reader acked what was written.
  bool wait_acked(std::chrono::milliseconds timeout) {
    return w_->wait_for_acknowledgments(qos::to_duration(timeout)) ==
           eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK;
  }
  void assert_liveliness() { w_->assert_liveliness(); }
  uint32_t offered_deadline_missed_total() const {
    fdds::OfferedDeadlineMissedStatus st;
    w_->get_offered_deadline_missed_status(st);
    return static_cast<uint32_t>(st.total_count);
  }
  fdds::StatusCondition& condition(fdds::StatusMask mask) {
    auto& c = w_->get_statuscondition();
    c.set_enabled_statuses(mask);
    return c;
  }
  fdds::DataWriter* get() const { return w_; }

 private:
  ParticipantPtr p_;
  std::unique_ptr<MatchedReaders> matches_;  // outlives w_ (deleted in ~Writer's body)
  fdds::Publisher* pub_ = nullptr;
  fdds::DataWriter* w_ = nullptr;
};

// Receive-thread dispatch (Reader::on_data): Fast DDS calls on_data_available on the thread of
// the transport that received the sample, so a handler run there costs one thread wake-up per
// delivery instead of two (transport thread, then the service thread behind a WaitSet); measured
// in docs/performance.md. Fast DDS calls it with the reader's own mutex held, hence the rules:
// - the handler takes only from its own reader, never blocks, and it is the only code that takes
//   from that reader (another thread taking while holding `lock` would invert the lock order);
// - every handler of a service and the service thread's own work share one mutex (`lock`).
class DataCallback : public fdds::DataReaderListener {
 public:
  DataCallback(std::mutex& lock, std::function<void()> handler) : lock_(lock), handler_(std::move(handler)) {}
  void on_data_available(fdds::DataReader*) override {
    // `lock` may be gone once stopped (a service's scope ended while samples still arrive, e.g.
    // from a writer that goes on after the run): never touch it then. state_ outlives both.
    std::lock_guard s(state_);
    if (stopped_) return;
    std::lock_guard g(lock_);
    if (!handler_) return;
    try {
      handler_();
    } catch (...) {  // never into the middleware's thread: stop, and let the service thread rethrow
      error_ = std::current_exception();
      handler_ = nullptr;
      failed_.set_trigger_value(true);
    }
  }
  // The handler never runs again once this returns (a running one is waited for), and `lock` is
  // never taken again. Not with `lock` held.
  void stop() {
    std::lock_guard s(state_);
    stopped_ = true;
  }
  // Triggered when the handler threw (attach it to the service thread's WaitSet).
  fdds::GuardCondition& failed() { return failed_; }
  // Service thread, without `lock` held: rethrows what the handler threw.
  void rethrow_if_failed() {
    std::lock_guard s(state_);  // error_ is set under state_
    if (error_) std::rethrow_exception(error_);
  }

 private:
  std::mutex state_;  // taken before lock_
  bool stopped_ = false;
  std::mutex& lock_;
  std::function<void()> handler_;
  std::exception_ptr error_;
  fdds::GuardCondition failed_;
};

// Returned by Reader::on_data: stops the handler when it goes out of scope. Declare it after
// everything the handler uses, so that it is destroyed first (also on an exception).
class [[nodiscard]] DataCallbackGuard {
 public:
  explicit DataCallbackGuard(DataCallback* c) : c_(c) {}
  ~DataCallbackGuard() { stop(); }
  DataCallbackGuard(DataCallbackGuard&& o) noexcept : c_(std::exchange(o.c_, nullptr)) {}
  DataCallbackGuard(const DataCallbackGuard&) = delete;
  DataCallbackGuard& operator=(const DataCallbackGuard&) = delete;
  DataCallbackGuard& operator=(DataCallbackGuard&&) = delete;
  // The handler never runs again once this returns. Not with the handler's lock held.
  void stop() {
    if (c_) c_->stop();
  }
  fdds::GuardCondition& failed() { return c_->failed(); }
  void rethrow_if_failed() { c_->rethrow_if_failed(); }

 private:
  DataCallback* c_;
};

// A writer's GUID as text, the same in every participant that matched it.
inline std::string guid_string(const fdds::InstanceHandle_t& writer) {
  std::ostringstream s;
  s << eprosima::fastrtps::rtps::iHandle2GUID(writer);
  return s.str();
}

// A matched writer a reader lost (Reader::writer_lost), with what it still has.
struct LostWriter {
  std::string writer;  ///< the lost writer's GUID (guid_string)
  int alive = 0;       ///< writers alive after the loss
  int matched = 0;     ///< writers matched after the loss
  std::string detail() const { return "alive " + std::to_string(alive) + ", matched " + std::to_string(matched); }
};

template <class T>
class Reader {
 public:
  Reader(ParticipantPtr p, const fdds::DataReaderQos& q, const char* topic_name = TypeTraits<T>::topic_name)
      : p_(std::move(p)), topic_(topic_name), loop_(admission::is_guarded(topic_name)) {
    if (loop_) p_->admission().watch(topic_);
    sub_ = p_->subscriber_for(topic_name);
    r_ = sub_->create_datareader(p_->topic<T>(topic_name), q);
    if (!r_) throw DdsError(std::string("cannot create reader on ") + topic_name + " (inconsistent QoS?)");
    // data_available by default: a WaitSet attached to condition() wakes on new samples.
    r_->get_statuscondition().set_enabled_statuses(fdds::StatusMask::data_available());
  }
  ~Reader() {
    if (r_) sub_->delete_datareader(r_);  // no callback after this; callback_ (a member) dies next
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // Takes one valid sample; false when none is left.
  bool take(T& sample) {
    fdds::SampleInfo info;
    return take(sample, info);
  }
  bool take(T& sample, fdds::SampleInfo& info) {
    while (r_->take_next_sample(&sample, &info) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      int region = 0;
      if constexpr (std::is_same_v<T, tsmpc::msg::LocalControl>) {
        // Secure mode: a worker may only speak for the region of its partition.
        if (!p_->local_control_allowed(info.publication_handle, sample.region())) continue;
        region = sample.region();
      }
      if (loop_ && !admitted(info.publication_handle, region)) {
        ++foreign_;
        continue;
      }
      last_writer_ = info.publication_handle;
      return true;
    }
    return false;
  }
  // Loop topics: from here on, only samples of the participant that wrote the last sample taken
  // (while it is alive). Call it once that sample proved valid.
  void bind_to_last_writer() {
    if (!loop_ || bound_) return;
    bound_ = eprosima::fastrtps::rtps::iHandle2GUID(last_writer_).guidPrefix;
    cached_ = fdds::HANDLE_NIL;
  }
  // Binds to the participant of a writer seen elsewhere (e.g. the writer of its READY event).
  void bind_to(const GuidPrefix& p) {
    if (!loop_) return;
    bound_ = p;
    cached_ = fdds::HANDLE_NIL;
  }
  const std::optional<GuidPrefix>& bound() const { return bound_; }
  // Samples not acted on because their writer is not admitted (admission.hpp).
  uint64_t foreign() const { return foreign_; }
  const fdds::InstanceHandle_t& last_writer() const { return last_writer_; }
  int matched() const {
    fdds::SubscriptionMatchedStatus st;
    r_->get_subscription_matched_status(st);
    return st.current_count;
  }
  // Since the last call: the matched writer that was lost (not alive any more, or unmatched),
  // nullopt if none. Enable liveliness_changed and subscription_matched on condition() to be
  // woken for it. When it returns, this reader's history has released the writer (Fast DDS 2.9.1
  // DataReaderImpl::update_liveliness_status): an EXCLUSIVE instance it owned has a new owner.
  // Not from a DataCallback.
  std::optional<LostWriter> writer_lost() {
    const fdds::StatusMask changes = r_->get_status_changes();
    if (!changes.is_active(fdds::StatusMask::liveliness_changed()) &&
        !changes.is_active(fdds::StatusMask::subscription_matched()))
      return std::nullopt;
    fdds::LivelinessChangedStatus lv;
    fdds::SubscriptionMatchedStatus ms;
    r_->get_liveliness_changed_status(lv);  // both reset their status change
    r_->get_subscription_matched_status(ms);
    const bool not_alive = lv.not_alive_count_change > 0 || lv.alive_count_change < 0;
    if (!not_alive && ms.current_count_change >= 0) return std::nullopt;
    return LostWriter{guid_string(not_alive ? lv.last_publication_handle : ms.last_publication_handle),
                      lv.alive_count, ms.current_count};
  }
  uint32_t requested_deadline_missed_total() const {
    fdds::RequestedDeadlineMissedStatus st;
    r_->get_requested_deadline_missed_status(st);
    return static_cast<uint32_t>(st.total_count);
  }
  fdds::StatusCondition& condition() { return r_->get_statuscondition(); }
  fdds::StatusCondition& condition(fdds::StatusMask mask) {
    auto& c = r_->get_statuscondition();
    c.set_enabled_statuses(mask);
    return c;
  }
  fdds::DataReader* get() const { return r_; }

  // Runs handler (under lock) on the receive thread whenever samples arrive (DataCallback's rules).
  // Install it before the samples can come (before READY): one that arrived earlier is only handled
  // with the next one. Once installed, the WaitSet no longer wakes on this reader's data.
  DataCallbackGuard on_data(std::mutex& lock, std::function<void()> handler) {
    if (callback_) throw DdsError(std::string("a data callback is already set on ") + TypeTraits<T>::topic_name);
    callback_ = std::make_unique<DataCallback>(lock, std::move(handler));
    auto& c = r_->get_statuscondition();
    fdds::StatusMask enabled = c.get_enabled_statuses();
    c.set_enabled_statuses(enabled >> fdds::StatusMask::data_available());
    if (r_->set_listener(callback_.get(), fdds::StatusMask::data_available()) !=
        eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK)
      throw DdsError(std::string("cannot set the data callback on ") + TypeTraits<T>::topic_name);
    return DataCallbackGuard(callback_.get());
  }

 private:
  // The verdict is cached for the last admitted writer until discovery changes anything.
  bool admitted(const fdds::InstanceHandle_t& writer, int region) {
    const uint64_t epoch = p_->discovery_epoch();
    if (writer == cached_ && region == cached_region_ && epoch == cached_epoch_) return true;
    if (p_->admit(topic_, writer, region, bound_) != admission::Verdict::admitted) return false;
    cached_ = writer;
    cached_region_ = region;
    cached_epoch_ = epoch;
    return true;
  }

  ParticipantPtr p_;
  std::string topic_;
  bool loop_ = false;
  fdds::Subscriber* sub_ = nullptr;
  fdds::DataReader* r_ = nullptr;
  std::unique_ptr<DataCallback> callback_;  // outlives r_ (deleted in ~Reader's body)
  fdds::InstanceHandle_t last_writer_;
  std::optional<GuidPrefix> bound_;
  fdds::InstanceHandle_t cached_;
  int cached_region_ = 0;
  uint64_t cached_epoch_ = 0;
  uint64_t foreign_ = 0;
};

// A WaitSet that detaches its conditions on destruction (a condition must not outlive the
// WaitSet it is attached to, nor be destroyed while attached).
// Clears a triggered matched status (publication or subscription) of the entity behind a status
// condition, as reading the status does. Fast DDS 2.9 triggers the condition on every match,
// also when a listener saw it, and clears it only when the status is read: a wait loop whose
// predicate does not read that status (a count kept by the listener, or a && that stops early)
// would find the condition triggered at once, and spin a core, until the predicate holds.
void consume_matched_status(fdds::Condition& c);

class Waiter {
 public:
  Waiter() = default;
  ~Waiter();
  Waiter(const Waiter&) = delete;
  Waiter& operator=(const Waiter&) = delete;
  void attach(fdds::Condition& c);
  // Returns the triggered conditions (empty on timeout).
  std::vector<fdds::Condition*> wait(std::chrono::nanoseconds timeout);
  std::vector<fdds::Condition*> wait_forever();

 private:
  fdds::WaitSet ws_;
  std::vector<fdds::Condition*> attached_;
};

}  // namespace tsmpc::dds
