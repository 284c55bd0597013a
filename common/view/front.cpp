#include "view/front.hpp"

namespace tsmpc::view {

Front::Front(Hub& hub, spdlog::logger& log, Options options, const std::vector<Asset>& assets,
             std::function<Clock::time_point()> now)
    : hub_(hub), log_(log), options_(std::move(options)), assets_(assets), now_(std::move(now)) {}

WsHandlers Front::handlers(std::function<Metadata()> metadata) {
  WsHandlers h;
  h.subprotocol = [](const std::vector<std::string>& offered) { return choose_subprotocol(offered); };
  h.open = [this, metadata = std::move(metadata)](uint64_t client) {
    hub_.open(client);
    out_->send_text(client, server_info_json(options_.name, options_.session_id, metadata()));
    out_->send_text(client, advertise_json(hub_.channels()));
    log_.info("client {} connected", client);
  };
  h.text = [this](uint64_t client, const std::string& text) {
    for (const auto& r : hub_.handle_text(client, text)) out_->send_text(client, r);
    if (on_message_) on_message_();
  };
  h.binary = [this](uint64_t client, size_t size) { out_->send_text(client, hub_.handle_binary(client, size)); };
  h.close = [this](uint64_t client, bool answered) {
    if (answered)
      log_.info("client {} gone ({} samples dropped for it)", client, hub_.dropped(client));
    else
      log_.warn("client {} gone without a close: what it had not read is lost ({} samples dropped for it before)",
                client, hub_.dropped(client));
    hub_.close(client);
  };
  h.http = [this](const std::string& resource) { return serve_asset(resource, assets_); };
  return h;
}

void Front::send_report(uint64_t client, const std::vector<std::string>& lines) {
  for (const auto& l : lines) out_->send_text(client, status_json(StatusLevel::warning, l));
  if (auto d = hub_.drop_report(client)) out_->send_text(client, *d);
}

void Front::send_reports(const std::vector<std::string>& lines) {
  for (const uint64_t c : hub_.clients()) send_report(c, lines);
}

void Front::report_every_second(std::function<std::vector<std::string>()> lines) {
  report_lines_ = std::move(lines);
  schedule_report();
}

void Front::schedule_report() {
  out_->after(std::chrono::seconds(1), [this] {
    send_reports(report_lines_());
    schedule_report();
  });
}

void Front::end_run(RunEndInputs in) {
  log_.info("the plant stopped the run: the recorder's last batch, what is queued, then closing");
  in_ = std::move(in);
  end_.emplace(now_(), std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.close_timeout_s)));
  await_last();
}

// The recorder's last batch (none to wait for once the recorder is gone), then the closing.
void Front::await_last() {
  const auto now = now_();
  if (end_->awaiting_last(now, in_.last_seen(), in_.recorder_matched())) {
    out_->after(RunEnd::kPoll, [this] { await_last(); });
    return;
  }
  if (!in_.last_seen()) log_.warn("the recorder's last batch did not come: the view may miss the run's end");
  end_->begin_closing(now);
  final_lines_ = in_.final_lines();
  close_step();
}

// Each client, once its queues went to the server's send queue and that queue to the write under
// way, gets its statuses and the close frame behind everything else, so it answers the close only
// after reading the run's end.
void Front::close_step() {
  std::vector<ClientHold> holds;
  for (const uint64_t c : out_->clients()) holds.push_back({c, hub_.queued(c), out_->buffered(c), hub_.dropped(c)});
  const ClosingStep s = end_->step(now_(), holds);
  for (const auto& c : s.cut) log_.warn("{}", c.line(options_.close_timeout_s));
  for (const auto& c : s.close) {
    send_report(c.client, final_lines_);
    log_.info("{}", c.line());
    out_->close(c.client, 1000, "run ended", c.handshake);
  }
  if (s.stop) {
    out_->stop();
    return;
  }
  out_->after(RunEnd::kPoll, [this] { close_step(); });
}

}  // namespace tsmpc::view
