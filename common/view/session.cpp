#include "view/session.hpp"

#include <algorithm>
#include <stdexcept>
#include <type_traits>
#include <variant>

namespace tsmpc::view {

namespace {
uint64_t queue_key(uint32_t channel, uint32_t instance) { return uint64_t{channel} << 32 | instance; }
}  // namespace

void History::append(const Sample& s) {
  if (capacity_ == 0) return;
  if (log_.size() == capacity_) {
    log_.pop_front();
    ++first_;
  }
  log_.push_back(s);
}

Session::Session(const std::vector<Channel>& channels, size_t capacity) : capacity_(capacity) {
  for (const auto& c : channels) topics_.push_back(c.topic);
  if (capacity == 0) throw std::invalid_argument("client queue capacity must be at least 1");
}

std::vector<std::string> Session::handle_text(std::string_view text) {
  std::vector<std::string> replies;
  const auto error = [&](const std::string& m) { replies.push_back(status_json(StatusLevel::error, m)); };
  std::visit(
      [&](auto&& m) {
        using M = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<M, ParseError>) {
          error("bad message: " + m.message);
        } else if constexpr (std::is_same_v<M, Unsupported>) {
          error("op \"" + m.op + "\" is not supported by this server (read-only: subscribe and unsubscribe)");
        } else if constexpr (std::is_same_v<M, Subscribe>) {
          for (const auto& it : m.items) {
            if (it.channel_id == 0 || it.channel_id > topics_.size()) {
              error("subscribe: unknown channel " + std::to_string(it.channel_id));
            } else if (by_subscription_.count(it.subscription_id)) {
              error("subscribe: subscription id " + std::to_string(it.subscription_id) + " is already in use");
            } else if (by_channel_.count(it.channel_id)) {
              error("subscribe: channel " + std::to_string(it.channel_id) + " is already subscribed (subscription " +
                    std::to_string(by_channel_.at(it.channel_id)) + ")");
            } else {
              by_subscription_[it.subscription_id] = it.channel_id;
              by_channel_[it.channel_id] = it.subscription_id;
            }
          }
        } else {
          for (const uint32_t id : m.subscription_ids) {
            const auto found = by_subscription_.find(id);
            if (found == by_subscription_.end()) {
              error("unsubscribe: unknown subscription " + std::to_string(id));
              continue;
            }
            // What is queued for it is no longer wanted (not a drop).
            const auto first = queues_.lower_bound(queue_key(found->second, 0));
            const auto last = queues_.lower_bound(queue_key(found->second + 1, 0));
            for (auto q = first; q != last; ++q) queued_ -= q->second.size();
            queues_.erase(first, last);
            by_channel_.erase(found->second);
            by_subscription_.erase(found);
          }
        }
      },
      parse_client_message(text));
  return replies;
}

std::string Session::handle_binary(size_t size) const {
  return status_json(StatusLevel::error, "binary message of " + std::to_string(size) +
                                             " bytes refused: this server is read-only (no clientPublish)");
}

void Session::offer(const Sample& s) {
  if (!by_channel_.count(s.channel)) return;
  auto& q = queues_[queue_key(s.channel, s.instance)];
  if (q.size() >= capacity_) {
    ++dropped_since_report_[s.channel];
    ++dropped_total_;
    q.pop_front();
    --queued_;
  }
  q.push_back({offered_++, s});
  ++queued_;
}

std::optional<std::string> Session::replay(const History& h, std::vector<bool> channels) {
  if (h.end() == h.begin()) return std::nullopt;
  replays_.push_back({&h, std::move(channels), h.begin(), h.end(), offered_});
  if (h.begin() == 0) return std::nullopt;
  return status_json(StatusLevel::warning, "the bridge holds the run's newest " + std::to_string(h.capacity()) +
                                               " samples (--history): the " + std::to_string(h.begin()) +
                                               " before them are not replayed");
}

size_t Session::queued() const {
  size_t n = queued_;
  for (const auto& r : replays_) n += r.end - std::min(r.end, std::max(r.next, r.history->begin()));
  return n;
}

std::deque<Session::Queued>* Session::oldest_queue() {
  std::deque<Queued>* first = nullptr;
  for (auto& [key, q] : queues_)
    if (!q.empty() && (!first || q.front().order < first->front().order)) first = &q;
  return first;
}

bool Session::next_replayed(Replay& r, std::vector<uint8_t>& out) {
  // What the history let go of before this client took it is a drop (of whichever channels).
  if (r.next < r.history->begin()) {
    const size_t lost = std::min(r.end, r.history->begin()) - r.next;
    replay_dropped_since_report_ += lost;
    dropped_total_ += lost;
    r.next += lost;
  }
  for (; r.next < r.end; ++r.next) {
    const Sample& s = r.history->at(r.next);
    const auto sub = by_channel_.find(s.channel);
    if (!r.channels[s.channel - 1] || sub == by_channel_.end()) continue;
    message_data_frame(sub->second, s.receive_time_ns, s.cdr->data(), s.cdr->size(), out);
    ++r.next;
    return true;
  }
  return false;
}

bool Session::next_frame(std::vector<uint8_t>& out) {
  std::deque<Queued>* first = oldest_queue();
  while (!replays_.empty() && (!first || first->front().order >= replays_.front().after)) {
    if (next_replayed(replays_.front(), out)) return true;
    replays_.pop_front();
  }
  if (!first) return false;
  const Sample& s = first->front().sample;
  message_data_frame(by_channel_.at(s.channel), s.receive_time_ns, s.cdr->data(), s.cdr->size(), out);
  first->pop_front();
  --queued_;
  return true;
}

std::optional<std::string> Session::drop_report() {
  if (dropped_since_report_.empty() && replay_dropped_since_report_ == 0) return std::nullopt;
  std::string m = "client too slow: dropped the oldest of its queues (" + std::to_string(capacity_) +
                  " samples a topic and instance):";
  bool first = true;
  if (replay_dropped_since_report_ > 0) {
    m += " " + std::to_string(replay_dropped_since_report_) + " of the run's replay (let go by the history first)";
    first = false;
    replay_dropped_since_report_ = 0;
  }
  for (const auto& [channel, n] : dropped_since_report_) {
    m += (first ? " " : ", ") + std::to_string(n) + " of " + topics_[channel - 1];
    first = false;
  }
  m += " (" + std::to_string(dropped_total_) + " in all)";
  dropped_since_report_.clear();
  return status_json(StatusLevel::warning, m);
}

std::optional<uint32_t> Session::subscription_of(uint32_t channel) const {
  const auto it = by_channel_.find(channel);
  if (it == by_channel_.end()) return std::nullopt;
  return it->second;
}

Hub::Hub(std::vector<Channel> channels, size_t capacity, size_t history)
    : channels_(std::move(channels)), capacity_(capacity), history_(history),
      subscribers_(std::make_unique<std::atomic<int>[]>(channels_.size())) {
  for (size_t i = 0; i < channels_.size(); ++i)
    if (channels_[i].id != i + 1) throw std::invalid_argument("channel ids must be 1..N in order");
}

std::optional<uint32_t> Hub::channel_of(std::string_view topic) const {
  for (const auto& c : channels_)
    if (c.topic == topic) return c.id;
  return std::nullopt;
}

void Hub::open(uint64_t client) {
  std::lock_guard g(mutex_);
  sessions_[client] = std::make_unique<Session>(channels_, capacity_);
}

void Hub::close(uint64_t client) {
  std::lock_guard g(mutex_);
  sessions_.erase(client);
  recount();
}

std::vector<std::string> Hub::handle_text(uint64_t client, std::string_view text) {
  std::lock_guard g(mutex_);
  const auto it = sessions_.find(client);
  if (it == sessions_.end()) return {};
  Session& session = *it->second;
  std::vector<bool> before;
  for (const auto& c : channels_) before.push_back(session.subscription_of(c.id).has_value());
  auto replies = session.handle_text(text);
  // A new subscription to a durable channel starts with what a late-joining DDS reader gets, to
  // another with the run so far.
  for (const auto& [key, sample] : newest_)
    if (!before[key.first - 1] && session.subscription_of(key.first)) session.offer(sample);
  std::vector<bool> fresh(channels_.size(), false);
  bool any = false;
  for (const auto& c : channels_)
    any |= fresh[c.id - 1] = !c.durable && !before[c.id - 1] && session.subscription_of(c.id).has_value();
  if (any)
    if (auto warning = session.replay(history_, std::move(fresh))) replies.push_back(*warning);
  recount();
  return replies;
}

std::string Hub::handle_binary(uint64_t client, size_t size) {
  std::lock_guard g(mutex_);
  const auto it = sessions_.find(client);
  return it == sessions_.end() ? std::string() : it->second->handle_binary(size);
}

bool Hub::wanted(uint32_t channel) const {
  if (channel < 1 || channel > channels_.size()) return false;
  return channels_[channel - 1].durable || history_.capacity() > 0 ||
         subscribers_[channel - 1].load(std::memory_order_relaxed) > 0;
}

bool Hub::publish(const Sample& s) {
  std::lock_guard g(mutex_);
  if (s.channel >= 1 && s.channel <= channels_.size()) {
    if (channels_[s.channel - 1].durable)
      newest_.insert_or_assign({s.channel, s.instance}, s);
    else
      history_.append(s);
  }
  bool any = false;
  for (auto& [id, session] : sessions_) {
    if (!session->subscription_of(s.channel)) continue;
    session->offer(s);
    any = true;
  }
  return any;
}

bool Hub::next_frame(uint64_t client, std::vector<uint8_t>& out) {
  std::lock_guard g(mutex_);
  const auto it = sessions_.find(client);
  return it != sessions_.end() && it->second->next_frame(out);
}

size_t Hub::queued(uint64_t client) const {
  std::lock_guard g(mutex_);
  const auto it = sessions_.find(client);
  return it == sessions_.end() ? 0 : it->second->queued();
}

std::vector<uint64_t> Hub::clients() const {
  std::lock_guard g(mutex_);
  std::vector<uint64_t> ids;
  for (const auto& [id, s] : sessions_) ids.push_back(id);
  return ids;
}

std::optional<std::string> Hub::drop_report(uint64_t client) {
  std::lock_guard g(mutex_);
  const auto it = sessions_.find(client);
  return it == sessions_.end() ? std::nullopt : it->second->drop_report();
}

uint64_t Hub::dropped(uint64_t client) const {
  std::lock_guard g(mutex_);
  const auto it = sessions_.find(client);
  return it == sessions_.end() ? 0 : it->second->dropped();
}

void Hub::recount() {
  for (size_t i = 0; i < channels_.size(); ++i) {
    int n = 0;
    for (const auto& [id, s] : sessions_) n += s->subscription_of(static_cast<uint32_t>(i + 1)) ? 1 : 0;
    subscribers_[i].store(n, std::memory_order_relaxed);
  }
}

}  // namespace tsmpc::view
