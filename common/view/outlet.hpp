#pragma once
// What the bridge's client side needs of its WebSocket server: sends, what waits in a client's
// send queue, the clients, a close, and work run on the server's thread. WsServer implements it;
// the flusher (flusher.hpp) and the client side (front.hpp) are written against it, so that they
// are unit-tested with a fake server. C++17, as ws_server.hpp, which includes it.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tsmpc::view {

class Outlet {
 public:
  virtual ~Outlet() = default;
  // Server thread only. False when the client is gone.
  virtual bool send_text(uint64_t client, const std::string& text) = 0;
  virtual bool send_binary(uint64_t client, const std::vector<uint8_t>& bytes) = 0;
  // Server thread only. Bytes handed to the socket but not yet written.
  virtual size_t buffered(uint64_t client) const = 0;
  // Server thread only. The connected clients.
  virtual std::vector<uint64_t> clients() const = 0;
  // Server thread only. The close frame behind what is queued for the client; the connection is
  // cut if the client has not answered it within `handshake`.
  virtual void close(uint64_t client, uint16_t code, const std::string& reason,
                     std::chrono::milliseconds handshake) = 0;
  // From any thread: the server's run() returns.
  virtual void stop() = 0;
  // From any thread: runs fn on the server's thread.
  virtual void post(std::function<void()> fn) = 0;
  // Runs fn on the server's thread after `delay` (once).
  virtual void after(std::chrono::milliseconds delay, std::function<void()> fn) = 0;
};

}  // namespace tsmpc::view
