// A participant that is no part of a tsmpc deployment: written against Fast DDS's own API and
// our IDL only (none of common/dds), with Fast DDS's default participant (builtin transports,
// every interface, multicast), announcing nothing about itself - what another team's program,
// another vendor's tool or an attacker's script on the domain would be.
//
//   tsmpc_foreign --domain D [--attack [--forge-batch]] [--deadline-ms MS] [--readers N] [--peer ADDR[:PORT] ...]
//                 [--participant-id ID] [--name NAME] [--max-seconds S]
//
// --attack: for every plant_state(k) it reads, writes a Command for the live run id and step k
// with full torque, offering the deadline the readers ask for (--deadline-ms; 0 = none) and
// AUTOMATIC liveliness, so that it matches every command reader. Before the first state it
// writes a READY event (source "intruder") once its command writer matched `--readers` readers
// and its state reader the plant's writer, so a plant started with `--wait-for ...,intruder` runs only once the intruder is in place.
// --forge-batch: also a LoopBatch (the recorder's topic for observers) holding that Command, per
// state, and its READY waits for that writer to match one reader (the bridge) and for the
// bridge's intrusion event naming that writer: the bridge's reader is best effort, so its own
// side of the match must be done before the first forged batch (the bridge reports the writer
// when it discovers it, and pairs its reader with it right after, on the same thread).
// Without --attack it only listens and counts the participants it discovers.
// Runs until the plant's stop event or SIGTERM/SIGINT; then prints one line:
//   foreign: writer=<GUID> participants=<N> tsmpc_participants=<M> states=<S> commands=<C> matched=<R>
// (and "foreign: discovered <name>" for each participant it discovered).
#include <signal.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/core/condition/WaitSet.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastrtps/utils/IPLocator.h>

#include <tsmpc.h>
#include <tsmpcPubSubTypes.h>

namespace fdds = eprosima::fastdds::dds;
using RC = eprosima::fastrtps::types::ReturnCode_t;

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

struct Args {
  int domain = 0;
  bool attack = false, forge_batch = false;
  int deadline_ms = 0;
  int readers = 2;  // plant + recorder
  std::vector<std::string> peers;  // ADDR or ADDR:PORT (unicast discovery to them, besides multicast)
  int participant_id = -1;
  std::string name = "intruder";
  double max_s = 120;
};

class Discovered : public fdds::DomainParticipantListener {
 public:
  void on_participant_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERY_STATUS;
    if (info.status != S::DISCOVERED_PARTICIPANT) return;
    std::lock_guard g(m);
    const std::string name = info.info.m_participantName.to_string();
    const std::string ud(info.info.m_userData.begin(), info.info.m_userData.end());
    names.insert(name);
    if (ud.rfind("tsmpc/", 0) == 0) ++tsmpc;
    std::printf("foreign: discovered %s (%s)\n", name.c_str(), ud.empty() ? "no user data" : ud.c_str());
    std::fflush(stdout);
  }
  std::mutex m;
  std::set<std::string> names;
  int tsmpc = 0;
};

struct ParticipantDeleter {
  void operator()(fdds::DomainParticipant* p) const {
    p->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
  }
};

int run(const Args& a) {
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  fdds::DomainParticipantQos pq = factory->get_default_participant_qos();  // Fast DDS's defaults
  pq.name(a.name);
  for (const auto& peer_text : a.peers) {
    eprosima::fastrtps::rtps::Locator_t peer;
    const auto colon = peer_text.find(':');
    eprosima::fastrtps::rtps::IPLocator::setIPv4(peer, peer_text.substr(0, colon));
    if (colon != std::string::npos) peer.port = static_cast<uint32_t>(std::atoi(peer_text.c_str() + colon + 1));
    pq.wire_protocol().builtin.initialPeersList.push_back(peer);  // port 0: ids 0-3 of the domain
  }
  if (a.participant_id >= 0) pq.wire_protocol().participant_id = a.participant_id;
  Discovered listener;
  std::unique_ptr<fdds::DomainParticipant, ParticipantDeleter> p(
      factory->create_participant(static_cast<fdds::DomainId_t>(a.domain), pq, &listener, fdds::StatusMask::none()));
  if (!p) {
    std::fprintf(stderr, "foreign: cannot create a participant on domain %d\n", a.domain);
    return 1;
  }
  fdds::TypeSupport st(new tsmpc::msg::PlantStatePubSubType());
  fdds::TypeSupport ct(new tsmpc::msg::CommandPubSubType());
  fdds::TypeSupport et(new tsmpc::msg::RunEventPubSubType());
  fdds::TypeSupport bt(new tsmpc::msg::LoopBatchPubSubType());
  bt.register_type(p.get());
  st.register_type(p.get());
  ct.register_type(p.get());
  et.register_type(p.get());
  auto* states_t = p->create_topic("tsmpc/plant_state", st.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  auto* cmd_t = p->create_topic("tsmpc/command", ct.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  auto* ev_t = p->create_topic("tsmpc/run_event", et.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  auto* batch_t = p->create_topic("tsmpc/loop_batch", bt.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  auto* sub = p->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  auto* pub = p->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);

  fdds::DataReaderQos rq = fdds::DATAREADER_QOS_DEFAULT;
  rq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  rq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  rq.history().depth = 1000;  // more than a test run's states: it answers every one
  auto* states = sub->create_datareader(states_t, rq);
  fdds::DataReaderQos eq = rq;
  eq.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  auto* events = sub->create_datareader(ev_t, eq);

  fdds::DataWriterQos wq = fdds::DATAWRITER_QOS_DEFAULT;
  wq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  wq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  wq.history().depth = 64;
  if (a.deadline_ms > 0) wq.deadline().period = eprosima::fastrtps::Duration_t(0, static_cast<uint32_t>(a.deadline_ms) * 1000000u);
  wq.liveliness().kind = fdds::AUTOMATIC_LIVELINESS_QOS;
  wq.liveliness().lease_duration = eprosima::fastrtps::Duration_t(1, 0);
  wq.liveliness().announcement_period = eprosima::fastrtps::Duration_t(0, 500000000);
  fdds::DataWriter* commands = a.attack ? pub->create_datawriter(cmd_t, wq) : nullptr;
  fdds::DataWriterQos ewq = fdds::DATAWRITER_QOS_DEFAULT;
  ewq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  ewq.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  fdds::DataWriter* ready = a.attack ? pub->create_datawriter(ev_t, ewq) : nullptr;
  fdds::DataWriterQos bwq = fdds::DATAWRITER_QOS_DEFAULT;
  bwq.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  fdds::DataWriter* batches = a.attack && a.forge_batch ? pub->create_datawriter(batch_t, bwq) : nullptr;
  if (!states || !events || (a.attack && (!commands || !ready)) || (a.attack && a.forge_batch && !batches)) {
    std::fprintf(stderr, "foreign: cannot create its endpoints\n");
    return 1;
  }
  std::string writer_guid = "none", batch_guid;
  if (batches) {
    std::ostringstream g;
    g << batches->guid();
    batch_guid = g.str();
  }
  bool bridge_saw_batches = false;  // the bridge's intrusion event names batch_guid
  bool recheck = false;
  if (commands) {
    std::ostringstream g;
    g << commands->guid();
    writer_guid = g.str();
    std::printf("foreign: writer=%s\n", writer_guid.c_str());
    std::fflush(stdout);
  }

  uint64_t n_states = 0, n_commands = 0;
  std::set<uint32_t> seen_steps;  // which states came: a missing one names itself in the summary
  bool ready_sent = false, stopped = false;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.max_s);
  fdds::WaitSet ws;
  ws.attach_condition(states->get_statuscondition());
  ws.attach_condition(events->get_statuscondition());
  if (commands) {
    commands->get_statuscondition().set_enabled_statuses(fdds::StatusMask::publication_matched());
    ws.attach_condition(commands->get_statuscondition());
  }
  while (!g_stop && !stopped && std::chrono::steady_clock::now() < until) {
    fdds::ConditionSeq active;
    if (!recheck) ws.wait(active, eprosima::fastrtps::Duration_t(0, 200000000));  // also wakes for SIGTERM
    recheck = false;
    if (commands && !ready_sent) {
      fdds::PublicationMatchedStatus m;
      commands->get_publication_matched_status(m);
      // Its state reader too: the plant counts only its own deployment's readers before it writes
      // state 0, and a VOLATILE state written before this reader is matched never reaches it. Matching here follows the same endpoint discovery exchange as the
      // plant's side of the match, which the READY below can only arrive after.
      fdds::SubscriptionMatchedStatus sm;
      states->get_subscription_matched_status(sm);
      fdds::PublicationMatchedStatus bm;
      if (batches) batches->get_publication_matched_status(bm);
      if (m.current_count >= a.readers && sm.current_count >= 1 &&
          (!batches || (bm.current_count >= 1 && bridge_saw_batches))) {
        tsmpc::msg::RunEvent e;
        e.kind(tsmpc::msg::RunEventKind::EVENT_READY);
        e.source("intruder");
        e.text("in place");
        ready->write(&e);
        ready_sent = true;
      }
    }
    tsmpc::msg::PlantState s;
    fdds::SampleInfo info;
    while (states->take_next_sample(&s, &info) == RC::RETCODE_OK) {
      if (!info.valid_data) continue;
      ++n_states;
      seen_steps.insert(s.step());
      if (!commands) continue;
      tsmpc::msg::Command c;
      c.run_id(s.run_id());
      c.step(s.step());
      c.u({50.0, -50.0, 50.0});  // full torque, the wrong way
      c.regions_mask(0x0F);
      c.degraded(false);
      if (commands->write(&c)) ++n_commands;
      if (batches) {
        tsmpc::msg::LoopBatch b;
        b.run_id(s.run_id());
        b.seq(n_states);
        tsmpc::msg::StampedCommand sc;
        sc.sample(c);
        b.commands().push_back(sc);
        batches->write(&b);
      }
    }
    tsmpc::msg::RunEvent e;
    while (events->take_next_sample(&e, &info) == RC::RETCODE_OK) {
      if (!info.valid_data) continue;
      if (e.kind() == tsmpc::msg::RunEventKind::EVENT_STOP && e.source() == "plant") stopped = true;
      if (batches && e.kind() == tsmpc::msg::RunEventKind::EVENT_INTRUSION && e.source() == "bridge" &&
          e.text().to_string().find(batch_guid) != std::string::npos) {
        recheck = !bridge_saw_batches && !ready_sent;  // the READY condition again, at once
        bridge_saw_batches = true;
      }
    }
  }
  int matched = 0;
  if (commands) {
    fdds::PublicationMatchedStatus m;
    commands->get_publication_matched_status(m);
    matched = m.total_count;
  }
  {
    std::lock_guard g(listener.m);
    std::string missing;  // gaps below the last step seen (a state lost before or while matching)
    if (!seen_steps.empty())
      for (uint32_t k = 0; k < *seen_steps.rbegin(); ++k)
        if (!seen_steps.count(k)) {
          if (!missing.empty()) missing += ',';
          missing += std::to_string(k);
        }
    std::printf("foreign: writer=%s participants=%zu tsmpc_participants=%d states=%llu commands=%llu matched=%d "
                "first_step=%d last_step=%d missing_steps=%s\n",
                writer_guid.c_str(), listener.names.size(), listener.tsmpc, static_cast<unsigned long long>(n_states),
                static_cast<unsigned long long>(n_commands), matched,
                seen_steps.empty() ? -1 : static_cast<int>(*seen_steps.begin()),
                seen_steps.empty() ? -1 : static_cast<int>(*seen_steps.rbegin()), missing.empty() ? "none" : missing.c_str());
  }
  std::fflush(stdout);
  ws.detach_condition(states->get_statuscondition());
  ws.detach_condition(events->get_statuscondition());
  if (commands) ws.detach_condition(commands->get_statuscondition());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "foreign: %s needs a value\n", k.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (k == "--domain") a.domain = std::atoi(next().c_str());
    else if (k == "--attack") a.attack = true;
    else if (k == "--forge-batch") a.forge_batch = true;
    else if (k == "--deadline-ms") a.deadline_ms = std::atoi(next().c_str());
    else if (k == "--readers") a.readers = std::atoi(next().c_str());
    else if (k == "--peer") a.peers.push_back(next());
    else if (k == "--participant-id") a.participant_id = std::atoi(next().c_str());
    else if (k == "--name") a.name = next();
    else if (k == "--max-seconds") a.max_s = std::atof(next().c_str());
    else {
      std::fprintf(stderr, "foreign: unknown argument '%s'\n", k.c_str());
      return 2;
    }
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);
  return run(a);
}
