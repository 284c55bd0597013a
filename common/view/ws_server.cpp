// Built as C++17 (websocketpp 0.8.2's templates are not valid C++20).
#define ASIO_STANDALONE
#include "view/ws_server.hpp"

#include <algorithm>
#include <map>
#include <stdexcept>

#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

namespace tsmpc::view {

namespace {
// websocketpp's default config with its access and error logs off (the bridge logs itself), and
// a 16 MiB message limit for the client's JSON (a subscribe is a few hundred bytes).
struct Config : websocketpp::config::asio {
  static const websocketpp::log::level elog_level = websocketpp::log::elevel::none;
  static const websocketpp::log::level alog_level = websocketpp::log::alevel::none;
  static const size_t max_message_size = 16 * 1024 * 1024;
};
using Server = websocketpp::server<Config>;
using Hdl = websocketpp::connection_hdl;
}  // namespace

struct WsServer::Impl {
  Server server;
  WsHandlers h;
  std::map<uint64_t, Hdl> by_id;
  std::map<Hdl, uint64_t, std::owner_less<Hdl>> ids;
  uint64_t next = 1;

  Server::connection_ptr con(uint64_t client) const {
    const auto it = by_id.find(client);
    if (it == by_id.end()) return nullptr;
    websocketpp::lib::error_code ec;
    auto c = const_cast<Server&>(server).get_con_from_hdl(it->second, ec);
    return ec ? nullptr : c;
  }
  void gone(Hdl hdl) {
    const auto it = ids.find(hdl);
    if (it == ids.end()) return;
    const uint64_t id = it->second;
    ids.erase(it);
    by_id.erase(id);
    websocketpp::lib::error_code ec;
    const auto c = server.get_con_from_hdl(hdl, ec);
    const bool answered = !ec && c->get_remote_close_code() != websocketpp::close::status::abnormal_close;
    if (h.close) h.close(id, answered);
  }
};

WsServer::WsServer(const std::string& address, uint16_t port, WsHandlers handlers, int socket_buffer)
    : impl_(std::make_unique<Impl>()) {
  auto& s = impl_->server;
  impl_->h = std::move(handlers);
  Impl* im = impl_.get();
  s.init_asio();
  s.set_reuse_addr(true);
  // After the accept: websocketpp's socket init handler runs on the socket before it is opened,
  // where the option is refused.
  if (socket_buffer > 0)
    s.set_tcp_post_init_handler([im, socket_buffer](Hdl hdl) {
      websocketpp::lib::error_code ec;
      const auto c = im->server.get_con_from_hdl(hdl, ec);
      if (ec) return;
      asio::error_code aec;
      c->get_raw_socket().set_option(asio::socket_base::send_buffer_size(socket_buffer), aec);
      if (aec) c->terminate(aec);  // a client is never served with a buffer other than asked
    });
  s.set_validate_handler([im](Hdl hdl) {
    auto c = im->server.get_con_from_hdl(hdl);
    const auto chosen = im->h.subprotocol ? im->h.subprotocol(c->get_requested_subprotocols()) : std::nullopt;
    if (!chosen) {
      c->set_status(websocketpp::http::status_code::bad_request);
      c->set_body("a WebSocket subprotocol foxglove.websocket.v1 or foxglove.sdk.v1 is required\n");
      return false;
    }
    c->select_subprotocol(*chosen);
    return true;
  });
  s.set_open_handler([im](Hdl hdl) {
    const uint64_t id = im->next++;
    im->by_id[id] = hdl;
    im->ids[hdl] = id;
    if (im->h.open) im->h.open(id);
  });
  s.set_close_handler([im](Hdl hdl) { im->gone(hdl); });
  s.set_fail_handler([im](Hdl hdl) { im->gone(hdl); });
  s.set_message_handler([im](Hdl hdl, Server::message_ptr msg) {
    const auto it = im->ids.find(hdl);
    if (it == im->ids.end()) return;
    if (msg->get_opcode() == websocketpp::frame::opcode::text) {
      if (im->h.text) im->h.text(it->second, msg->get_payload());
    } else if (im->h.binary) {
      im->h.binary(it->second, msg->get_payload().size());
    }
  });
  s.set_http_handler([im](Hdl hdl) {
    auto c = im->server.get_con_from_hdl(hdl);
    HttpReply r{404, "text/plain", "not found\n"};
    if (c->get_request().get_method() != "GET") {
      r = {405, "text/plain", "only GET\n"};
    } else if (im->h.http) {
      r = im->h.http(c->get_resource());
    }
    c->set_status(static_cast<websocketpp::http::status_code::value>(r.status));
    c->replace_header("Content-Type", r.content_type);
    c->replace_header("Cache-Control", "no-store");
    c->set_body(r.body);
  });
  websocketpp::lib::error_code ec;
  asio::ip::address addr = asio::ip::make_address(address, ec);
  if (ec) throw std::invalid_argument("bridge: --address " + address + " is not an IP address: " + ec.message());
  s.listen(asio::ip::tcp::endpoint(addr, port), ec);
  if (ec) throw std::runtime_error("bridge: cannot listen on " + address + ":" + std::to_string(port) + ": " + ec.message());
  s.start_accept(ec);
  if (ec) throw std::runtime_error("bridge: cannot accept on " + address + ":" + std::to_string(port) + ": " + ec.message());
}

WsServer::~WsServer() = default;

uint16_t WsServer::port() const {
  websocketpp::lib::error_code ec;
  const auto ep = impl_->server.get_local_endpoint(ec);
  return ec ? 0 : ep.port();
}

void WsServer::run() { impl_->server.run(); }

void WsServer::stop() {
  Impl* im = impl_.get();
  asio::post(im->server.get_io_service(), [im] {
    websocketpp::lib::error_code ec;
    im->server.stop_listening(ec);
    im->server.stop();
  });
}

void WsServer::post(std::function<void()> fn) { asio::post(impl_->server.get_io_service(), std::move(fn)); }

void WsServer::after(std::chrono::milliseconds delay, std::function<void()> fn) {
  auto t = std::make_shared<asio::steady_timer>(impl_->server.get_io_service(), delay);
  t->async_wait([t, fn = std::move(fn)](const asio::error_code& ec) {
    if (!ec) fn();
  });
}

bool WsServer::send_text(uint64_t client, const std::string& text) {
  auto c = impl_->con(client);
  if (!c) return false;
  return !c->send(text, websocketpp::frame::opcode::text);
}

bool WsServer::send_binary(uint64_t client, const std::vector<uint8_t>& bytes) {
  auto c = impl_->con(client);
  if (!c) return false;
  return !c->send(bytes.data(), bytes.size(), websocketpp::frame::opcode::binary);
}

size_t WsServer::buffered(uint64_t client) const {
  auto c = impl_->con(client);
  return c ? c->get_buffered_amount() : 0;
}

void WsServer::close(uint64_t client, uint16_t code, const std::string& reason, std::chrono::milliseconds handshake) {
  auto c = impl_->con(client);
  if (!c) return;
  // websocketpp's timer starts when the frame is queued, not when it is written, so its default
  // (5 s) would cut a slow client still reading what precedes the frame.
  c->set_close_handshake_timeout(static_cast<long>(std::max<std::chrono::milliseconds::rep>(1, handshake.count())));
  websocketpp::lib::error_code ec;
  c->close(code, reason, ec);
}

std::vector<uint64_t> WsServer::clients() const {
  std::vector<uint64_t> v;
  for (const auto& [id, h] : impl_->by_id) v.push_back(id);
  return v;
}

}  // namespace tsmpc::view
