// tsmpc-bridge: the live view of a run (docs/view.md); this file is its wiring (CLI, QoS, handlers),
// its logic is common/view. Reads every tsmpc topic, the loop topics from the recorder's batches
// (what was recorded is what is forwarded), and serves them with the Foxglove WebSocket protocol
// and the built-in page. An observer (admission::is_observer): best-effort readers nobody waits
// for and bounded client queues, so neither a slow bridge nor a slow client slows the loop.
#include <sys/resource.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>

#include "assets.hpp"
#include "service_util.hpp"
#include "proc/exit_code.hpp"
#include "view/flusher.hpp"
#include "view/forward.hpp"
#include "view/front.hpp"
#include "view/site.hpp"

namespace tdds = tsmpc::dds;
namespace view = tsmpc::view;
using namespace tsmpc::svc;
using tsmpc::ExitCode;
namespace fdds = eprosima::fastdds::dds;

int main(int argc, char** argv) {
  tdds::ShutdownSignal sig;
  CLI::App app{"tsmpc-bridge: the live view (Foxglove WebSocket protocol and a built-in web page) of a run"};
  tdds::CommonOptions o;
  tdds::add_common_options(app, o);
  std::string address = "127.0.0.1";
  int port = 8765;
  int queue = 8192, history = 1 << 18, flush_ms = 20, socket_buffer = 0, send_buffer = 1 << 20, nice = 10;
  double close_timeout = 10.0;
  bool allow_remote = false;
  app.add_option("--address", address, "Address to listen on (beyond loopback only with --allow-remote)")
      ->capture_default_str();
  app.add_option("--port", port, "TCP port of the WebSocket and the page (0 = any free port, printed)")
      ->check(CLI::Range(0, 65535))->capture_default_str();
  app.add_option("--queue", queue, "Samples queued per client, topic and instance (region) at most; the oldest is dropped beyond (counted)")
      ->check(CLI::Range(1, 1 << 22))->capture_default_str();
  app.add_option("--history", history, "Samples of the run held for clients that connect late: they get the run "
                 "from its start (0 = none; beyond, the oldest are let go and such a client told)")
      ->check(CLI::Range(0, 1 << 26))->capture_default_str();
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
  if (!view::is_loopback(address) && !allow_remote) {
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
    if (!view::is_loopback(address))
      ctx.log().warn("listening on {} beyond loopback (--allow-remote): the run is readable, unauthenticated, "
                     "by anyone who reaches port {}", address, port);
    const Mode mode = ctx.mode();
    auto part = ctx.participant();
    const auto obs = [](fdds::DataReaderQos q) { return tdds::qos::observer_reader(std::move(q)); };
    view::Hub hub(view::bridge_channels(std::string(tsmpc::bridge::idl_text())), static_cast<size_t>(queue),
                  static_cast<size_t>(history));

    std::mutex mu;  // the service mutex of every handler
    view::LoopForward loop(part, hub);
    // Durable (once per run or worker; KEEP_LAST writers: a stalled reader never blocks them).
    view::Forward<msg::ControllerConfig> configs(part, tdds::qos::controller_config_reader(),
                                                 tdds::topic::controller_config, hub);
    view::Forward<msg::RunInfo> infos(part, tdds::qos::run_info_reader(), tdds::topic::run_info, hub);
    view::Forward<msg::RunEvent> events(part, obs(tdds::qos::run_event_reader()), tdds::topic::run_event, hub);
    view::Forward<msg::RunEvent> diags(part, obs(tdds::qos::run_event_reader()), tdds::topic::run_diagnostic, hub);
    view::Forward<msg::AdminRequest> requests(part, obs(tdds::qos::run_event_reader()), tdds::topic::admin_request, hub);
    view::Forward<msg::AdminReply> replies(part, obs(tdds::qos::run_event_reader()), tdds::topic::admin_reply, hub);

    std::string run_id, run_mode;  // for serverInfo (under mu)
    std::atomic<bool> stop_seen{false};
    infos.on_sample = [&](const msg::RunInfo& ri, const fdds::InstanceHandle_t&) {
      run_id = ri.run_id().to_string();
      run_mode = ri.mode().to_string();
    };

    // The WebSocket side: one thread (the server's), which alone sends.
    bool draining = false;
    view::Front front(hub, ctx.log(), {"tsmpc-bridge", std::to_string(::getpid()), close_timeout},
                      tsmpc::bridge::assets());
    std::unique_ptr<view::WsServer> server;
    try {
      server = std::make_unique<view::WsServer>(address, static_cast<uint16_t>(port), front.handlers([&] {
        std::lock_guard g(mu);
        return view::Metadata{{"run_id", run_id}, {"mode", run_mode}, {"domain", std::to_string(o.domain)}};
      }), socket_buffer);
    } catch (const std::invalid_argument& e) {  // --address is not an IP address
      std::fprintf(stderr, "tsmpc-bridge: error: %s\n", e.what());
      return to_int(ExitCode::bad_input);
    }
    front.attach(*server);
    view::Flusher flusher(hub, *server, std::chrono::milliseconds(flush_ms), static_cast<size_t>(send_buffer));
    front.on_message([&] { flusher.notify(); });

    // The plant's stop (only from the participant announcing the plant, as every service checks).
    events.on_sample = [&](const msg::RunEvent& e, const fdds::InstanceHandle_t& writer) {
      if (e.kind() == msg::RunEventKind::EVENT_STOP && e.source() == "plant" && part->announced_as(writer, "plant"))
        stop_seen.store(true);
    };
    std::vector<tdds::DataCallbackGuard> guards;
    // The readers' callbacks: per-step path: no. The bridge is an observer (docs/architecture.md):
    // its best-effort readers are never waited for, and a callback only queues for the clients.
    fdds::GuardCondition greeted;  // the recorder's first batch came (the READY below)
    bool greet_signalled = false, last_signalled = false;  // under mu
    guards.push_back(loop.reader().on_data(mu, [&] {
      if (loop.drain(hub)) flusher.notify();
      if (loop.greeted() && !std::exchange(greet_signalled, true)) greeted.set_trigger_value(true);
      if (loop.last_seen() && !std::exchange(last_signalled, true))  // loop::LastBatchAcks
        server->post([&] { ctx.event(msg::RunEventKind::EVENT_VIEWED, 0, "the recorder's last loop batch came"); });
    }));
    const auto install = [&](auto&... f) {
      (guards.push_back(f.reader().on_data(mu, [&] {
         if (f.drain(hub)) flusher.notify();
       })),
       ...);
    };
    install(configs, infos, diags, requests, replies);
    // What the bridge did not forward, when it changed: logged, and to every client (once a second)
    // or to the one being closed (at the end).
    const auto changed_lines = [&] {
      const uint64_t le = events.lost(), ld = diags.lost();  // not under mu (Forward::lost)
      std::unique_lock g(mu);
      auto lines = loop.report();
      for (auto r : {events.report(le), diags.report(ld)})
        if (r) lines.push_back(*r);
      g.unlock();
      for (const auto& l : lines) ctx.log().warn("{}", l);
      return lines;
    };
    guards.push_back(events.reader().on_data(mu, [&] {
      if (events.drain(hub)) flusher.notify();
      if (stop_seen.load() && o.exit_on_stop && !draining) {
        draining = true;
        // After the stop: the recorder's last batch, then each client closed behind what was held
        // for it, or cut at --close-timeout (view::RunEnd).
        server->post([&] {
          front.end_run({[&] { return loop.last_seen(); }, [&] { return loop.reader().matched() > 0; }, changed_lines});
        });
      }
    }));
    front.report_every_second(changed_lines);

    // SIGINT/SIGTERM and a failed handler end the server; READY once the recorder's greeting batch
    // came (what it records from then on reaches the bridge), for a plant started with the bridge in
    // its --wait-for (the default list does not name it: a run never waits for its view unless asked to).
    view::Watcher watcher(sig, guards, greeted, [&] { ctx.ready("observing: the recorder's loop batches"); },
                          [&] { server->stop(); });
    std::printf("tsmpc-bridge: listening on http://%s:%u/ (ws://%s:%u, subprotocol %s)\n", address.c_str(),
                server->port(), address.c_str(), server->port(), view::kSubprotocol);
    std::fflush(stdout);
    ctx.log().info("domain {}, mode {}, {} channels, client queue {} samples, history {} samples", o.domain,
                   tdds::to_string(mode), hub.channels().size(), queue, history);
    server->run();
    watcher.join();
    for (auto& g : guards) g.stop();
    for (auto& g : guards) g.rethrow_if_failed();
    ctx.log().info("bridge stopped");
    ctx.flush();
    return to_int(ExitCode::ok);
  } catch (const std::exception& e) {
    return exit_on_error("tsmpc-bridge", e);
  }
}
