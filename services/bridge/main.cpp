// tsmpc-bridge: the live view of a run. Reads every tsmpc topic (never writes one: its only
// writers are the ServiceContext's event writers, for its intrusion reports) and serves them on
// one port with the Foxglove WebSocket protocol (one channel per topic, the sample's CDR bytes
// against the project's IDL) and the built-in page (services/bridge/www, embedded). It is an
// observer (admission::is_observer): its readers never count towards a start-up, they are best
// effort (qos::observer_reader) so no writer waits for them, and each client has a bounded queue
// (oldest dropped, counted, reported as a status), so neither a slow bridge nor a slow client
// slows the loop. Loop-topic samples pass the same admission as every service's.
#include <atomic>
#include <cstdio>
#include <thread>

#include <fastdds/rtps/common/SerializedPayload.h>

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

constexpr size_t kMaxBuffered = 1 << 20;  // bytes in websocketpp's send queue before we hold back

// One DDS topic forwarded to one channel: its reader, the type that re-serialises the samples
// (the CDR bytes Foxglove's `cdr` encoding expects, encapsulation header included) and the counts.
template <class T>
class Forward {
 public:
  using Type = typename tdds::TypeTraits<T>::PubSubType;
  Forward(tdds::ParticipantPtr p, const fdds::DataReaderQos& q, const char* topic, uint32_t channel)
      : reader_(std::move(p), q, topic), topic_(topic), channel_(channel), payload_(type_.m_typeSize) {}

  // Receive thread (under the service mutex): everything that arrived to the hub. Returns
  // whether any client got something.
  bool drain(view::Hub& hub) {
    bool any = false;
    T s;
    fdds::SampleInfo info;
    while (reader_.take(s, info)) {
      ++forwarded_;
      after_take(s);
      if (!hub.wanted(channel_)) continue;
      payload_.length = 0;
      payload_.pos = 0;
      if (!type_.serialize(&s, &payload_)) {
        ++serialize_failures_;
        continue;
      }
      int64_t t = info.reception_timestamp.to_ns();
      if (t <= 0)
        t = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
                .count();
      auto bytes = std::make_shared<const std::vector<uint8_t>>(payload_.data, payload_.data + payload_.length);
      any |= hub.publish({channel_, static_cast<uint64_t>(t), std::move(bytes)});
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
    const uint64_t foreign = reader_.foreign();
    if (foreign == foreign_reported_ && lost == lost_reported_ &&
        serialize_failures_ == failures_reported_)
      return std::nullopt;
    foreign_reported_ = foreign;
    lost_reported_ = lost;
    failures_reported_ = serialize_failures_;
    return std::string(topic_) + ": " + std::to_string(foreign) + " samples of writers not admitted (not forwarded), " +
           std::to_string(lost_reported_) + " lost before the bridge (best effort), " +
           std::to_string(serialize_failures_) + " not serialisable";
  }
  std::function<void(const T&, const fdds::InstanceHandle_t&)> on_sample;  // e.g. the stop watch

 private:
  void after_take(const T& s) {
    if (on_sample) on_sample(s, reader_.last_writer());
  }
  tdds::Reader<T> reader_;
  const char* topic_;
  uint32_t channel_;
  Type type_;
  eprosima::fastrtps::rtps::SerializedPayload_t payload_;
  uint64_t forwarded_ = 0, serialize_failures_ = 0;
  uint64_t foreign_reported_ = 0, lost_reported_ = 0, failures_reported_ = 0;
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
  int queue = 8192, flush_ms = 20, socket_buffer = 0;
  int expect_workers = tsmpc::deploy::loop_writers(tdds::topic::local_control);  // deploy/deployment.hpp
  bool allow_remote = false;
  app.add_option("--address", address, "Address to listen on (beyond loopback only with --allow-remote)")
      ->capture_default_str();
  app.add_option("--port", port, "TCP port of the WebSocket and the page (0 = any free port, printed)")
      ->check(CLI::Range(0, 65535))->capture_default_str();
  app.add_option("--queue", queue, "Samples queued per client at most; the oldest is dropped beyond (counted)")
      ->check(CLI::Range(1, 1 << 22))->capture_default_str();
  app.add_option("--flush-ms", flush_ms, "Send what the clients' queues hold at most once per this many ms (0 = at once)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  app.add_option("--socket-buffer", socket_buffer, "Each client's TCP send buffer in bytes (0 = the system's)")
      ->check(CLI::Range(0, 1 << 26))->capture_default_str();
  app.add_option("--expect-workers", expect_workers, "LocalControl writers matched before the bridge's READY event")
      ->check(CLI::Range(0, 64))->capture_default_str();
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

  try {
    tdds::ServiceContext ctx("bridge", o, sig);
    if (!is_loopback(address))
      ctx.log().warn("listening on {} beyond loopback (--allow-remote): the run is readable, unauthenticated, "
                     "by anyone who reaches port {}",
                     address, port);
    const Mode mode = ctx.mode();
    auto part = ctx.participant();
    const tdds::Period none{0};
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
    for (const auto& [t, s] : topics)
      channels.push_back({static_cast<uint32_t>(channels.size() + 1), t, s, idl});
    view::Hub hub(channels, static_cast<size_t>(queue));
    const auto ch = [&](const char* t) { return *hub.channel_of(t); };

    std::mutex mu;  // the service mutex of every handler
    Forward<msg::PlantState> states(part, obs(tdds::qos::plant_state_reader(mode, none)), tdds::topic::plant_state,
                                    ch(tdds::topic::plant_state));
    Forward<msg::Membership> mems(part, obs(tdds::qos::membership_reader(mode, none)), tdds::topic::membership,
                                  ch(tdds::topic::membership));
    Forward<msg::LocalControl> locals(part, obs(tdds::qos::local_control_reader(mode, none, ctx.failover())),
                                      tdds::topic::local_control, ch(tdds::topic::local_control));
    Forward<msg::Command> cmds(part, obs(tdds::qos::command_reader(mode, none)), tdds::topic::command,
                               ch(tdds::topic::command));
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
    h.close = [&](uint64_t client) {
      ctx.log().info("client {} gone ({} samples dropped for it)", client, hub.dropped(client));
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
        while (server->buffered(c) < kMaxBuffered && hub.next_frame(c, frame)) server->send_binary(c, frame);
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
    install(states);
    install(mems);
    install(locals);
    install(cmds);
    install(configs);
    install(infos);
    install(diags);
    install(requests);
    install(replies);
    // What the bridge did not forward, to every client when it changed: once a second and at the end.
    const auto report_now = [&] {
      std::vector<std::string> lines;
      const uint64_t ls = states.lost(), lm = mems.lost(), ll = locals.lost(), lc = cmds.lost(), le = events.lost(),
                     ld = diags.lost();
      {
        std::lock_guard g(mu);
        for (auto r : {states.report(ls), mems.report(lm), locals.report(ll), cmds.report(lc), events.report(le),
                       diags.report(ld)})
          if (r) lines.push_back(*r);
      }
      for (const uint64_t c : hub.clients()) {
        for (const auto& l : lines) server->send_text(c, view::status_json(view::StatusLevel::warning, l));
        if (auto d = hub.drop_report(c)) server->send_text(c, *d);
      }
      for (const auto& l : lines) ctx.log().warn("{}", l);
    };
    // After the stop: the queues are sent (bounded: 3 s), then every client is closed and the server stops.
    std::function<void()> drain_step;
    drain_step = [&] {
      bool empty = true;
      for (const uint64_t c : hub.clients()) empty &= hub.queued(c) == 0 && server->buffered(c) == 0;
      if (!empty) {
        server->after(std::chrono::milliseconds(10), drain_step);
        return;
      }
      report_now();
      for (const uint64_t c : server->clients()) server->close(c, 1000, "run ended");
      server->stop();
    };
    guards.push_back(events.reader().on_data(mu, [&] {
      if (events.drain(hub)) notify();
      if (stop_seen.load() && o.exit_on_stop && !draining) {
        draining = true;
        server->post([&] {
          ctx.log().info("the plant stopped the run: sending what is queued, then closing");
          drain_step();
          server->after(std::chrono::seconds(3), [&] { server->stop(); });
        });
      }
    }));

    std::function<void()> report;
    report = [&] {
      report_now();
      server->after(std::chrono::seconds(1), report);
    };
    server->after(std::chrono::seconds(1), report);

    // The watcher thread: SIGINT/SIGTERM and a failed handler end the server; and once every loop
    // topic's writers are matched (plant, estimator, --expect-workers workers, blender) it publishes
    // READY, for a plant started with the bridge in its --wait-for (the default list does not
    // name it: a run never waits for its view unless asked to).
    fdds::GuardCondition done;
    tdds::Waiter w;
    w.attach(sig.guard());
    w.attach(done);
    for (auto& g : guards) w.attach(g.failed());
    const auto sm = fdds::StatusMask::subscription_matched();
    for (auto* c : {&states.reader().condition(sm), &mems.reader().condition(sm), &locals.reader().condition(sm),
                    &cmds.reader().condition(sm)})
      w.attach(*c);
    std::thread watcher([&] {
      bool ready = false;
      for (;;) {
        w.wait_forever();
        if (sig.requested() || done.get_trigger_value()) break;
        bool failed = false;
        for (auto& g : guards) failed |= g.failed().get_trigger_value();
        if (failed) break;
        // Reading the matched counts also clears the conditions.
        const int s = states.reader().matched(), m = mems.reader().matched(), l = locals.reader().matched(),
                  c = cmds.reader().matched();
        if (!ready && s >= tsmpc::deploy::loop_writers(tdds::topic::plant_state) &&
            m >= tsmpc::deploy::loop_writers(tdds::topic::membership) && l >= expect_workers &&
            c >= tsmpc::deploy::loop_writers(tdds::topic::command)) {
          ready = true;
          ctx.ready("observing: plant_state, membership, local_control x" + std::to_string(l) + ", command matched");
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
