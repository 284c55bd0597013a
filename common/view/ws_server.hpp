#pragma once
// A WebSocket + HTTP server on one port (websocketpp 0.8.2 over standalone asio, one thread).
// websocketpp 0.8.2 does not compile as C++20, so this header is C++17 and hides it (pimpl);
// its implementation is the only file built as C++17 (target tsmpc_ws).
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "view/outlet.hpp"

namespace tsmpc::view {

struct HttpReply {
  int status = 200;
  std::string content_type;
  std::string body;
};

struct WsHandlers {
  // Chooses the subprotocol among those offered; nullopt refuses the connection (HTTP 400).
  std::function<std::optional<std::string>(const std::vector<std::string>& offered)> subprotocol;
  std::function<void(uint64_t client)> open;
  std::function<void(uint64_t client, const std::string& text)> text;
  std::function<void(uint64_t client, size_t size)> binary;
  // Also after a failed or broken connection; `answered`: the client sent a close frame (its own
  // or the answer to ours), so it read everything sent before ours.
  std::function<void(uint64_t client, bool answered)> close;
  std::function<HttpReply(const std::string& path)> http;  // a plain HTTP GET
};

class WsServer : public Outlet {
 public:
  // Listens on address:port (port 0: any free one). Throws std::invalid_argument when address is
  // not an IP address, std::runtime_error when it cannot listen there; both name the address.
  // socket_buffer > 0: each connection's SO_SNDBUF (bytes), which bounds what the kernel holds for
  // a client that does not read (0: the system's autotuning, megabytes on loopback).
  WsServer(const std::string& address, uint16_t port, WsHandlers handlers, int socket_buffer = 0);
  ~WsServer() override;
  WsServer(const WsServer&) = delete;
  WsServer& operator=(const WsServer&) = delete;

  uint16_t port() const;
  // Runs the server's thread's loop until stop(); handlers run on it.
  void run();
  // From any thread.
  void stop() override;
  void post(std::function<void()> fn) override;
  // Runs fn on the server's thread after `delay` (once).
  void after(std::chrono::milliseconds delay, std::function<void()> fn) override;

  // Server thread only. False when the client is gone.
  bool send_text(uint64_t client, const std::string& text) override;
  bool send_binary(uint64_t client, const std::vector<uint8_t>& bytes) override;
  // Bytes handed to the socket but not yet written (websocketpp's own send queue).
  size_t buffered(uint64_t client) const override;
  // Sends the close frame behind what is already queued or being written for the client; the
  // connection is cut if the client has not answered it within `handshake` (it then loses what
  // it had not read).
  void close(uint64_t client, uint16_t code, const std::string& reason, std::chrono::milliseconds handshake) override;
  std::vector<uint64_t> clients() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tsmpc::view
