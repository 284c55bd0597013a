// tsmpc-bridge: the live view of a run. Reads every tsmpc topic (never writes one: its only
// writers are the ServiceContext's event writers, for its intrusion reports) and serves them on
// one port with the Foxglove WebSocket protocol (one channel per topic, the sample's CDR bytes
// against the project's IDL) and the built-in page (services/bridge/www, embedded). The loop
// topics' samples come from the recorder's batches (tsmpc/loop_batch, dds/loop_batch.hpp), with
// the recorder's receive times: one delivery per batch instead of seven per step, the bridge's
// cost (docs/performance.md, "The bridge"); what the recorder admitted and recorded is what is
// forwarded, and the batches themselves pass admission (the recorder's only). It is an observer
// (admission::is_observer): its readers never count towards a start-up, they are best effort
// (qos::observer_reader, qos::loop_batch_reader) so no writer waits for them, and each client has
// a bounded queue per topic and instance (oldest dropped, counted, reported as a status), so neither
// a slow bridge nor a slow client slows the loop, and a client that fell behind still gets the newest.
#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>
#include <set>
#include <thread>
#include <utility>

#include <fastdds/rtps/common/SerializedPayload.h>

#include <tsmpc/dds/loop_batch.hpp>

#include "assets.hpp"
#include "deploy/deployment.hpp"
#include "service_util.hpp"
#include "proc/exit_code.hpp"
#include "view/session.hpp"
#include "view/ws_server.hpp"

namespace tdds = tsmpc::dds;
namespace view = tsmpc::view;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;

namespace {

// After the plant's stop, how long the recorder's last batch is waited for: its drain (the
// recorder's --drain-timeout, 5 s by default) and a margin.
constexpr auto kLastBatchWait = std::chrono::seconds(8);

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The samples of one topic to its channel: the type that re-serialises them (the CDR bytes
// Foxglove's `cdr` encoding expects, encapsulation header included) and what failed.
template <class T>
class Encoder {
 public:
  explicit Encoder(uint32_t channel) : channel_(channel), payload_(type_.m_typeSize) {}
  // Receive thread (under the service mutex). Returns whether any client got it.
  bool publish(view::Hub& hub, const T& s, int64_t receive_ns) {
    if (!hub.wanted(channel_)) return false;
    payload_.length = 0;
    payload_.pos = 0;
    if (!type_.serialize(const_cast<T*>(&s), &payload_)) {
      ++failures_;
      return false;
    }
    auto bytes = std::make_shared<const std::vector<uint8_t>>(payload_.data, payload_.data + payload_.length);
    uint32_t instance = 0;  // the key the client's queues keep the newest of (a region)
    if constexpr (requires { s.region(); }) instance = s.region();
    return hub.publish(
        {channel_, instance, static_cast<uint64_t>(receive_ns > 0 ? receive_ns : now_ns()), std::move(bytes)});
  }
  uint64_t failures() const { return failures_; }

 private:
  uint32_t channel_;
  typename tdds::TypeTraits<T>::PubSubType type_;
  eprosima::fastrtps::rtps::SerializedPayload_t payload_;
  uint64_t failures_ = 0;
};

// One line of what the bridge did not forward on a topic, when it changed since the last call.
class Unforwarded {
 public:
  std::optional<std::string> report(const std::string& topic, uint64_t foreign, uint64_t lost, uint64_t failures,
                                     const char* foreign_means) {
    if (foreign == foreign_ && lost == lost_ && failures == failures_) return std::nullopt;
    foreign_ = foreign;
    lost_ = lost;
    failures_ = failures;
    return topic + ": " + std::to_string(foreign) + " samples of writers not admitted (" + foreign_means + "), " +
           std::to_string(lost) + " lost before the bridge (best effort), " + std::to_string(failures) +
           " not serialisable";
  }

 private:
  uint64_t foreign_ = 0, lost_ = 0, failures_ = 0;
};

// One DDS topic forwarded to one channel: its reader, its encoder and the counts.
template <class T>
class Forward {
 public:
  Forward(tdds::ParticipantPtr p, const fdds::DataReaderQos& q, const char* topic, uint32_t channel)
      : reader_(std::move(p), q, topic), topic_(topic), encoder_(channel) {}

  // Receive thread (under the service mutex): everything that arrived to the hub. Returns
  // whether any client got something.
  bool drain(view::Hub& hub) {
    bool any = false;
    T s;
    fdds::SampleInfo info;
    while (reader_.take(s, info)) {
      after_take(s);
      any |= encoder_.publish(hub, s, info.reception_timestamp.to_ns());
    }
    return any;
  }
  tdds::Reader<T>& reader() { return reader_; }
  const char* topic() const { return topic_; }
  // Samples lost before the bridge (best effort). Never with the service mutex held: Fast DDS
  // holds the reader's mutex while a handler waits for the service mutex (lock order reader -> service).
  uint64_t lost() const {
    fdds::SampleLostStatus st;
    reader_.get()->get_sample_lost_status(st);
    return static_cast<uint64_t>(st.total_count);
  }
  // What the bridge did not forward, as a line, when it changed since the last call (service mutex
  // held; `lost` from lost(), taken before).
  std::optional<std::string> report(uint64_t lost) {
    return unforwarded_.report(topic_, reader_.foreign(), lost, encoder_.failures(), "not forwarded");
  }
  std::function<void(const T&, const fdds::InstanceHandle_t&)> on_sample;  // e.g. the stop watch

 private:
  void after_take(const T& s) {
    if (on_sample) on_sample(s, reader_.last_writer());
  }
  tdds::Reader<T> reader_;
  const char* topic_;
  Encoder<T> encoder_;
  Unforwarded unforwarded_;
};

// The loop topics, from the recorder's batches: each sample to its topic's channel with the
// recorder's receive time; the counts of what the recorder did not admit and of lost batches
// come with them (dds/loop_batch.hpp).
class LoopForward {
 public:
  LoopForward(tdds::ParticipantPtr p, const view::Hub& hub)
      : reader_(std::move(p), tdds::qos::loop_batch_reader()),
        states_(*hub.channel_of(tdds::topic::plant_state)),
        mems_(*hub.channel_of(tdds::topic::membership)),
        locals_(*hub.channel_of(tdds::topic::local_control)),
        cmds_(*hub.channel_of(tdds::topic::command)) {}

  // Receive thread (under the service mutex).
  bool drain(view::Hub& hub) {
    bool any = false;
    msg::LoopBatch b;
    while (reader_.take(b)) {
      greeted_.store(true);
      gaps_.accept(b);
      // In the order the recorder received them (each array is), so that a client's drop-oldest
      // queue keeps the newest samples of every topic, not the last topic's of the batch.
      std::size_t i = 0, j = 0, k = 0, l = 0;
      const auto& st = b.states();
      const auto& me = b.memberships();
      const auto& lo = b.local_controls();
      const auto& co = b.commands();
      constexpr int64_t kNone = std::numeric_limits<int64_t>::max();
      for (;;) {
        const int64_t ts = i < st.size() ? st[i].times().recv_ns() : kNone;
        const int64_t tm = j < me.size() ? me[j].times().recv_ns() : kNone;
        const int64_t tl = k < lo.size() ? lo[k].times().recv_ns() : kNone;
        const int64_t tc = l < co.size() ? co[l].times().recv_ns() : kNone;
        const int64_t first = std::min({ts, tm, tl, tc});
        if (i == st.size() && j == me.size() && k == lo.size() && l == co.size()) break;
        if (ts == first) {
          any |= states_.publish(hub, st[i].sample(), ts);
          ++i;
        } else if (tm == first) {
          any |= mems_.publish(hub, me[j].sample(), tm);
          ++j;
        } else if (tl == first) {
          any |= locals_.publish(hub, lo[k].sample(), tl);
          ++k;
        } else {
          any |= cmds_.publish(hub, co[l].sample(), tc);
          ++l;
        }
      }
      last_.store(b.last());
    }
    return any;
  }
  tdds::Reader<msg::LoopBatch>& reader() { return reader_; }
  // A batch came: the recorder matched this reader, so what it records from now on reaches it.
  bool greeted() const { return greeted_.load(); }
  // The recorder's last batch of a run came.
  bool last_seen() const { return last_.load(); }
  // Lines for what changed (service mutex held).
  std::vector<std::string> report() {
    std::vector<std::string> lines;
    const auto add = [&](std::optional<std::string> l) {
      if (l) lines.push_back(std::move(*l));
    };
    using BT = tdds::BatchTopic;
    add(u_[0].report(tdds::topic::plant_state, gaps_.foreign(BT::plant_state), gaps_.lost(BT::plant_state),
                     states_.failures(), "by the recorder: not recorded, not forwarded"));
    add(u_[1].report(tdds::topic::membership, gaps_.foreign(BT::membership), gaps_.lost(BT::membership),
                     mems_.failures(), "by the recorder: not recorded, not forwarded"));
    add(u_[2].report(tdds::topic::local_control, gaps_.foreign(BT::local_control), gaps_.lost(BT::local_control),
                     locals_.failures(), "by the recorder: not recorded, not forwarded"));
    add(u_[3].report(tdds::topic::command, gaps_.foreign(BT::command), gaps_.lost(BT::command), cmds_.failures(),
                     "by the recorder: not recorded, not forwarded"));
    add(u_[4].report(tdds::topic::loop_batch, reader_.foreign(), 0, 0, "not forwarded"));
    return lines;
  }

 private:
  tdds::Reader<msg::LoopBatch> reader_;
  Encoder<msg::PlantState> states_;
  Encoder<msg::Membership> mems_;
  Encoder<msg::LocalControl> locals_;
  Encoder<msg::Command> cmds_;
  tdds::LoopBatchGaps gaps_;
  std::array<Unforwarded, 5> u_;
  std::atomic<bool> greeted_{false}, last_{false};
};

bool is_loopback(const std::string& address) {
  return address.rfind("127.", 0) == 0 || address == "::1" || address == "localhost";
}

}  // namespace

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-bridge: the live view (Foxglove WebSocket protocol and a built-in web page) of a run"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string address = "127.0.0.1";
  int port = 8765;
  int queue = 8192, flush_ms = 20, socket_buffer = 0, send_buffer = 1 << 20, nice = 10;
  double close_timeout = 10.0;
  bool allow_remote = false;
  app.add_option("--address", address, "Address to listen on (beyond loopback only with --allow-remote)")
      ->capture_default_str();
  app.add_option("--port", port, "TCP port of the WebSocket and the page (0 = any free port, printed)")
      ->check(CLI::Range(0, 65535))->capture_default_str();
  app.add_option("--queue", queue, "Samples queued per client, topic and instance (region) at most; the oldest is dropped beyond (counted)")
      ->check(CLI::Range(1, 1 << 22))->capture_default_str();
  app.add_option("--flush-ms", flush_ms, "Send what the clients' queues hold at most once per this many ms (0 = at once)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  app.add_option("--send-buffer", send_buffer,
                 "Bytes waiting in the WebSocket library's send queue for a client before the bridge holds "
                 "back (what it holds then is in the client's queues, oldest dropped)")
      ->check(CLI::Range(1024, 1 << 28))->capture_default_str();
  app.add_option("--socket-buffer", socket_buffer, "Each client's TCP send buffer in bytes (0 = the system's)")
      ->check(CLI::Range(0, 1 << 26))->capture_default_str();
  app.add_option("--close-timeout", close_timeout,
                 "After the run's last batch, seconds the clients get to take what is held for them; what "
                 "is still held then is dropped (logged)")
      ->check(CLI::Range(0.001, 3600.0))->capture_default_str();
  app.add_option("--nice", nice,
                 "CPU priority (nice value) of the whole bridge: above the loop's services' 0, so that on busy "
                 "cores the loop goes first")
      ->check(CLI::Range(0, 19))->capture_default_str();
  app.add_flag("--allow-remote", allow_remote,
               "Listen on an address beyond loopback: anyone who reaches it sees the run (no authentication)");
  tdds::parse_or_exit(app, argc, argv);
  if (!is_loopback(address) && !allow_remote) {
    std::fprintf(stderr,
                 "tsmpc-bridge: error: --address %s is beyond loopback: anyone reaching it reads the run "
                 "unauthenticated; add --allow-remote to do it anyway\n",
                 address.c_str());
    return to_int(ExitCode::bad_input);
  }

  // Before the middleware's and the WebSocket server's threads start: Linux gives a thread's nice
  // value to the threads it creates, and setpriority sets only the calling thread's (the shutdown
  // signal's thread, started first and only ever in sigwait, keeps its own).
  errno = 0;
  if (::setpriority(PRIO_PROCESS, 0, nice) != 0) {
    std::fprintf(stderr, "tsmpc-bridge: error: --nice %d: %s\n", nice, std::strerror(errno));
    return to_int(ExitCode::bad_input);
  }

  try {
    tdds::ServiceContext ctx("bridge", o, sig);
    if (!is_loopback(address))
      ctx.log().warn("listening on {} beyond loopback (--allow-remote): the run is readable, unauthenticated, "
                     "by anyone who reaches port {}",
                     address, port);
    const Mode mode = ctx.mode();
    auto part = ctx.participant();
    const auto obs = [](fdds::DataReaderQos q) { return tdds::qos::observer_reader(std::move(q)); };

    // One channel per topic, ids 1.. in this order.
    const std::string idl(tsmpc::bridge::idl_text());
    const std::vector<std::pair<const char*, const char*>> topics = {
        {tdds::topic::plant_state, "tsmpc::msg::PlantState"},
        {tdds::topic::membership, "tsmpc::msg::Membership"},
        {tdds::topic::local_control, "tsmpc::msg::LocalControl"},
        {tdds::topic::command, "tsmpc::msg::Command"},
        {tdds::topic::controller_config, "tsmpc::msg::ControllerConfig"},
        {tdds::topic::run_info, "tsmpc::msg::RunInfo"},
        {tdds::topic::run_event, "tsmpc::msg::RunEvent"},
        {tdds::topic::run_diagnostic, "tsmpc::msg::RunEvent"},
        {tdds::topic::admin_request, "tsmpc::msg::AdminRequest"},
        {tdds::topic::admin_reply, "tsmpc::msg::AdminReply"}};
    std::vector<view::Channel> channels;
    // Durable as their DDS topics (TRANSIENT_LOCAL, written once per run or worker): a client
    // that subscribes during a run gets them first, so a page opened late knows the run's Ts.
    const auto durable = [](const std::string& t) { return t == tdds::topic::run_info || t == tdds::topic::controller_config; };
    for (const auto& [t, s] : topics)
      channels.push_back({static_cast<uint32_t>(channels.size() + 1), t, s, idl, durable(t)});
    view::Hub hub(channels, static_cast<size_t>(queue));
    const auto ch = [&](const char* t) { return *hub.channel_of(t); };

    std::mutex mu;  // the service mutex of every handler
    LoopForward loop(part, hub);
    // Durable, written once per run or per worker: reliable and TRANSIENT_LOCAL (KEEP_LAST
    // writers: a stalled reader never blocks them), so a client joining late sees them.
    Forward<msg::ControllerConfig> configs(part, tdds::qos::controller_config_reader(), tdds::topic::controller_config,
                                           ch(tdds::topic::controller_config));
    Forward<msg::RunInfo> infos(part, tdds::qos::run_info_reader(), tdds::topic::run_info, ch(tdds::topic::run_info));
    Forward<msg::RunEvent> events(part, obs(tdds::qos::run_event_reader()), tdds::topic::run_event,
                                  ch(tdds::topic::run_event));
    Forward<msg::RunEvent> diags(part, obs(tdds::qos::run_event_reader()), tdds::topic::run_diagnostic,
                                 ch(tdds::topic::run_diagnostic));
    Forward<msg::AdminRequest> requests(part, obs(tdds::qos::run_event_reader()), tdds::topic::admin_request,
                                        ch(tdds::topic::admin_request));
    Forward<msg::AdminReply> replies(part, obs(tdds::qos::run_event_reader()), tdds::topic::admin_reply,
                                     ch(tdds::topic::admin_reply));

    std::string run_id, run_mode;  // for serverInfo (under mu)
    std::atomic<bool> stop_seen{false};
    infos.on_sample = [&](const msg::RunInfo& ri, const fdds::InstanceHandle_t&) {
      run_id = ri.run_id().to_string();
      run_mode = ri.mode().to_string();
    };

    // The WebSocket side: one thread (the server's), which alone sends.
    std::atomic<bool> flush_pending{false};
    bool retry_armed = false, draining = false;
    std::unique_ptr<view::WsServer> server;
    std::function<void()> flush;
    view::WsHandlers h;
    h.subprotocol = [](const std::vector<std::string>& offered) { return view::choose_subprotocol(offered); };
    h.open = [&](uint64_t client) {
      hub.open(client);
      std::string id, m;
      {
        std::lock_guard g(mu);
        id = run_id;
        m = run_mode;
      }
      server->send_text(client, view::server_info_json("tsmpc-bridge", std::to_string(::getpid()),
                                                       {{"run_id", id}, {"mode", m}, {"domain", std::to_string(o.domain)}}));
      server->send_text(client, view::advertise_json(hub.channels()));
      ctx.log().info("client {} connected", client);
    };
    h.text = [&](uint64_t client, const std::string& text) {
      for (const auto& r : hub.handle_text(client, text)) server->send_text(client, r);
    };
    h.binary = [&](uint64_t client, size_t size) { server->send_text(client, hub.handle_binary(client, size)); };
    h.close = [&](uint64_t client, bool answered) {
      if (answered)
        ctx.log().info("client {} gone ({} samples dropped for it)", client, hub.dropped(client));
      else
        ctx.log().warn("client {} gone without a close: what it had not read is lost ({} samples dropped for it before)",
                       client, hub.dropped(client));
      hub.close(client);
    };
    h.http = [](const std::string& resource) {
      std::string path = resource.substr(0, resource.find('?'));
      if (path == "/") path = "/index.html";
      for (const auto& a : tsmpc::bridge::assets())
        if (a.path == path) return view::HttpReply{200, std::string(a.content_type), std::string(a.data, a.size)};
      return view::HttpReply{404, "text/plain", "not found: " + path + "\n"};
    };
    try {
      server = std::make_unique<view::WsServer>(address, static_cast<uint16_t>(port), std::move(h), socket_buffer);
    } catch (const std::invalid_argument& e) {  // --address is not an IP address
      std::fprintf(stderr, "tsmpc-bridge: error: %s\n", e.what());
      return to_int(ExitCode::bad_input);
    }
    // Sends what the clients' queues hold, as far as each socket takes it; a client whose socket
    // is full is retried in 5 ms (its queue keeps filling meanwhile, oldest dropped).
    flush = [&] {
      flush_pending.store(false);
      bool backlog = false;
      std::vector<uint8_t> frame;
      for (const uint64_t c : hub.clients()) {
        while (server->buffered(c) < static_cast<size_t>(send_buffer) && hub.next_frame(c, frame)) server->send_binary(c, frame);
        backlog |= hub.queued(c) > 0;
      }
      if (backlog && !retry_armed) {
        retry_armed = true;
        server->after(std::chrono::milliseconds(5), [&] {
          retry_armed = false;
          flush();
        });
      }
    };
    // One flush per --flush-ms at most: the first sample after a flush schedules the next one, so
    // the WebSocket thread (and the client) wake up once per batch, not once per sample.
    const auto notify = [&] {
      if (flush_pending.exchange(true)) return;
      if (flush_ms == 0)
        server->post(flush);
      else
        server->post([&] { server->after(std::chrono::milliseconds(flush_ms), flush); });
    };

    // The plant's stop (only from the participant announcing the plant, as every service checks).
    events.on_sample = [&](const msg::RunEvent& e, const fdds::InstanceHandle_t& writer) {
      if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && part->announced_as(writer, "plant"))
        stop_seen.store(true);
    };
    std::vector<tdds::DataCallbackGuard> guards;
    // The readers' callbacks: per-step path: no. The bridge is an observer (docs/architecture.md):
    // its best-effort readers are never waited for, and a callback only queues for the clients.
    const auto install = [&](auto& f) {
      guards.push_back(f.reader().on_data(mu, [&] {
        if (f.drain(hub)) notify();
      }));
    };
    fdds::GuardCondition greeted;  // the recorder's first batch came (the READY below)
    bool greet_signalled = false;  // under mu
    guards.push_back(loop.reader().on_data(mu, [&] {
      if (loop.drain(hub)) notify();
      if (loop.greeted() && !std::exchange(greet_signalled, true)) greeted.set_trigger_value(true);
    }));
    install(configs);
    install(infos);
    install(diags);
    install(requests);
    install(replies);
    // What the bridge did not forward, when it changed: logged, and to every client (once a second)
    // or to the one being closed (at the end).
    const auto changed_lines = [&] {
      std::vector<std::string> lines;
      const uint64_t le = events.lost(), ld = diags.lost();
      {
        std::lock_guard g(mu);
        lines = loop.report();
        for (auto r : {events.report(le), diags.report(ld)})
          if (r) lines.push_back(*r);
      }
      for (const auto& l : lines) ctx.log().warn("{}", l);
      return lines;
    };
    const auto send_report = [&](uint64_t c, const std::vector<std::string>& lines) {
      for (const auto& l : lines) server->send_text(c, view::status_json(view::StatusLevel::warning, l));
      if (auto d = hub.drop_report(c)) server->send_text(c, *d);
    };
    const auto report_now = [&] {
      const auto lines = changed_lines();
      for (const uint64_t c : hub.clients()) send_report(c, lines);
    };
    // After the stop: the recorder's last batch (bounded: kLastBatchWait; none to wait for once
    // the recorder is gone). Then each client, once its queues went to the server's send queue and
    // that queue to the write under way, gets its statuses and the close frame behind everything
    // else, so a client that stalled and resumes still gets the run's end and answers the close
    // only after reading it. The server stops once every client answered, or --close-timeout
    // after the last batch, when the log says what each remaining client was cut with.
    std::function<void()> await_last, close_step;
    std::optional<std::chrono::steady_clock::time_point> last_deadline;
    std::chrono::steady_clock::time_point close_deadline;
    std::vector<std::string> final_lines;
    std::set<uint64_t> closing;
    await_last = [&] {
      if (!last_deadline) last_deadline = std::chrono::steady_clock::now() + kLastBatchWait;
      if (!loop.last_seen() && loop.reader().matched() > 0 && std::chrono::steady_clock::now() < *last_deadline) {
        server->after(std::chrono::milliseconds(10), await_last);
        return;
      }
      if (!loop.last_seen()) ctx.log().warn("the recorder's last batch did not come: the view may miss the run's end");
      close_deadline = std::chrono::steady_clock::now() +
                       std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(close_timeout));
      final_lines = changed_lines();
      close_step();
    };
    close_step = [&] {
      if (std::chrono::steady_clock::now() >= close_deadline) {
        for (const uint64_t c : server->clients())
          ctx.log().warn("client {}: not done within --close-timeout {} s: cut, {}; {} samples still queued and {} bytes "
                         "in the server's send queue dropped, beside the {} dropped while it was too slow",
                         c, close_timeout, closing.count(c) ? "its close unanswered (not all read)" : "never closed",
                         hub.queued(c), server->buffered(c), hub.dropped(c));
        server->stop();
        return;
      }
      for (const uint64_t c : hub.clients()) {
        if (closing.count(c) || hub.queued(c) > 0 || server->buffered(c) > 0) continue;
        closing.insert(c);
        send_report(c, final_lines);
        ctx.log().info("client {}: its queues are sent ({} samples dropped for it): closing behind them", c, hub.dropped(c));
        // The handshake's own bound is later than ours: the deadline above cuts and says so.
        const auto left =
            std::chrono::duration_cast<std::chrono::milliseconds>(close_deadline - std::chrono::steady_clock::now());
        server->close(c, 1000, "run ended", left + std::chrono::seconds(1));
      }
      if (server->clients().empty()) {
        server->stop();
        return;
      }
      server->after(std::chrono::milliseconds(10), close_step);
    };
    guards.push_back(events.reader().on_data(mu, [&] {
      if (events.drain(hub)) notify();
      if (stop_seen.load() && o.exit_on_stop && !draining) {
        draining = true;
        server->post([&] {
          ctx.log().info("the plant stopped the run: the recorder's last batch, what is queued, then closing");
          await_last();
        });
      }
    }));

    std::function<void()> report;
    report = [&] {
      report_now();
      server->after(std::chrono::seconds(1), report);
    };
    server->after(std::chrono::seconds(1), report);

    // The watcher thread: SIGINT/SIGTERM and a failed handler end the server; and once the
    // recorder's greeting batch came (its batch writer matched this reader: what it records from
    // then on reaches the bridge) it publishes READY, for a plant started with the bridge in its
    // --wait-for (the default list does not name it: a run never waits for its view unless asked to).
    fdds::GuardCondition done;
    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(done);
    w.attach(greeted);
    for (auto& g : guards) w.attach(g.failed());
    std::thread watcher([&] {
      bool ready = false;
      for (;;) {
        w.wait_forever();
        if (sig.requested() || done.get_trigger_value()) break;
        bool failed = false;
        for (auto& g : guards) failed |= g.failed().get_trigger_value();
        if (failed) break;
        if (!ready && greeted.get_trigger_value()) {
          ready = true;
          greeted.set_trigger_value(false);
          ctx.ready("observing: the recorder's loop batches");
        }
      }
      server->stop();
    });
    std::printf("tsmpc-bridge: listening on http://%s:%u/ (ws://%s:%u, subprotocol %s)\n", address.c_str(),
                server->port(), address.c_str(), server->port(), view::kSubprotocol);
    std::fflush(stdout);
    ctx.log().info("domain {}, mode {}, {} channels, client queue {} samples", o.domain, tdds::to_string(mode),
                   channels.size(), queue);
    server->run();
    done.set_trigger_value(true);
    watcher.join();
    for (auto& g : guards) g.stop();
    for (auto& g : guards) g.rethrow_if_failed();
    ctx.log().info("bridge stopped");
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-bridge: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
}
