#pragma once
// The bridge's side of its WebSocket clients, on the server's thread: what a client is sent when
// it connects (serverInfo with the run's metadata, the channels), its messages answered, its
// leaving logged, the page's files, the warnings of what was not forwarded, and the end of the
// run: the wait for the recorder's last batch, then each client closed behind what was held for it
// or cut at the close timeout, as RunEnd decides (closing.hpp). Written against an Outlet and a
// logger, the time passed in: unit-tested in tests/bridge with a fake server and a fake clock.
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <spdlog/logger.h>

#include "view/closing.hpp"
#include "view/outlet.hpp"
#include "view/session.hpp"
#include "view/site.hpp"
#include "view/ws_server.hpp"

namespace tsmpc::view {

using Metadata = std::vector<std::pair<std::string, std::string>>;

// What the end of the run reads of the DDS side, on the server's thread.
struct RunEndInputs {
  std::function<bool()> last_seen;         // the recorder's last batch came
  std::function<bool()> recorder_matched;  // a batch writer is matched
  std::function<std::vector<std::string>()> final_lines;  // what was not forwarded, taken once
};

class Front {
 public:
  struct Options {
    std::string name;        // serverInfo's
    std::string session_id;  // serverInfo's
    double close_timeout_s = 10.0;  // after the last batch, for the clients to take what is held for them
  };
  Front(Hub& hub, spdlog::logger& log, Options options, const std::vector<Asset>& assets,
        std::function<Clock::time_point()> now = [] { return Clock::now(); });
  Front(const Front&) = delete;
  Front& operator=(const Front&) = delete;

  // The server's handlers; `metadata` (serverInfo's, taken when a client connects) may lock.
  WsHandlers handlers(std::function<Metadata()> metadata);
  // What everything sends through, once it exists (the server is built with the handlers).
  void attach(Outlet& out) { out_ = &out; }
  // Called after each message of a client (a subscription may have queued the run so far for it).
  void on_message(std::function<void()> f) { on_message_ = std::move(f); }

  // Server thread: the lines as warning statuses, then a status of its drops since the last one.
  void send_report(uint64_t client, const std::vector<std::string>& lines);
  void send_reports(const std::vector<std::string>& lines);  // to every client
  // Server thread: `lines()` sent to every client once a second from now on.
  void report_every_second(std::function<std::vector<std::string>()> lines);
  // Server thread, once, after the plant's stop: the end of the run, until the server is stopped.
  void end_run(RunEndInputs in);

 private:
  void schedule_report();
  void await_last();
  void close_step();

  Hub& hub_;
  spdlog::logger& log_;
  Options options_;
  const std::vector<Asset>& assets_;
  std::function<Clock::time_point()> now_;
  Outlet* out_ = nullptr;
  RunEndInputs in_;
  std::optional<RunEnd> end_;
  std::vector<std::string> final_lines_;
  std::function<std::vector<std::string>()> report_lines_;
  std::function<void()> on_message_;
};

}  // namespace tsmpc::view
