#pragma once
// A WebSocket server for the bridge's client side that runs nothing by itself: sends are kept,
// each client's send queue is a byte count the test empties, and posted and timed work waits
// until the test runs it.
#include <chrono>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "view/outlet.hpp"

namespace tsmpc::view::test {

class FakeOutlet : public Outlet {
 public:
  struct Timer {
    std::chrono::milliseconds delay;
    std::function<void()> fn;
  };
  struct Close {
    uint64_t client;
    uint16_t code;
    std::string reason;
    std::chrono::milliseconds handshake;
  };

  bool send_text(uint64_t client, const std::string& text) override {
    texts[client].push_back(text);
    return true;
  }
  bool send_binary(uint64_t client, const std::vector<uint8_t>& bytes) override {
    frames[client].push_back(bytes);
    queue_bytes[client] += bytes.size();
    return true;
  }
  size_t buffered(uint64_t client) const override {
    const auto it = queue_bytes.find(client);
    return it == queue_bytes.end() ? 0 : it->second;
  }
  std::vector<uint64_t> clients() const override { return {connected.begin(), connected.end()}; }
  void close(uint64_t client, uint16_t code, const std::string& reason, std::chrono::milliseconds handshake) override {
    closes.push_back({client, code, reason, handshake});
  }
  void stop() override { stopped = true; }
  void post(std::function<void()> fn) override { posted.push_back(std::move(fn)); }
  void after(std::chrono::milliseconds delay, std::function<void()> fn) override {
    timers.push_back({delay, std::move(fn)});
  }

  // Runs what was posted so far (not what that posts).
  void run_posted() {
    auto p = std::move(posted);
    posted.clear();
    for (auto& f : p) f();
  }
  // Runs the timers set so far, each once (not those they set).
  void run_timers() {
    auto t = std::move(timers);
    timers.clear();
    for (auto& x : t) x.fn();
  }

  std::map<uint64_t, std::vector<std::string>> texts;
  std::map<uint64_t, std::vector<std::vector<uint8_t>>> frames;
  std::map<uint64_t, size_t> queue_bytes;
  std::set<uint64_t> connected;
  std::vector<Close> closes;
  bool stopped = false;
  std::vector<std::function<void()>> posted;
  std::vector<Timer> timers;
};

}  // namespace tsmpc::view::test
