#include "deploy/deployment.hpp"

#include <algorithm>

namespace tsmpc::deploy {
namespace {

static_assert(kRegions >= 1 && kRegions <= 9, "instance names carry the region as one digit");

bool contains(std::span<const char* const> topics, std::string_view t) {
  return std::any_of(topics.begin(), topics.end(), [&](const char* x) { return t == x; });
}

std::vector<Instance> instances_of(const Service& s) {
  std::vector<Instance> out;
  if (!s.per_region) {
    out.push_back({&s, s.name, 0, s.participant_id});
    return out;
  }
  for (int r = 1; r <= s.instances(); ++r)
    out.push_back({&s, std::string(s.name) + "-" + std::to_string(r), r, s.participant_id < 0 ? -1 : s.participant_id + r - 1});
  return out;
}

template <class Pred>
int count_loop_instances(Pred pred) {
  int n = 0;
  for (const auto& s : kServices)
    if (s.role == Role::loop && pred(s)) n += s.instances();
  return n;
}

// LocalControl is keyed by region, and DDS permissions cannot restrict a key: partitions do.
constexpr std::string_view kRegionKeyed = topic::local_control;

}  // namespace

bool Service::writes_topic(std::string_view topic) const { return contains(writes, topic); }
bool Service::reads_topic(std::string_view topic) const { return contains(reads, topic); }

std::vector<Instance> instances(Role role) {
  std::vector<Instance> out;
  for (const auto& s : kServices)
    if (s.role == role)
      for (auto& i : instances_of(s)) out.push_back(std::move(i));
  return out;
}

std::vector<Instance> all_instances() {
  std::vector<Instance> out;
  for (Role r : {Role::loop, Role::observer, Role::tool})
    for (auto& i : instances(r)) out.push_back(std::move(i));
  return out;
}

std::optional<Instance> instance(std::string_view name) {
  // Parsed, not looked up in instances(): admission asks on the readers' taking path.
  for (const auto& s : kServices) {
    const std::string_view base = s.name;
    if (!s.per_region) {
      if (name == base) return Instance{&s, std::string(name), 0, s.participant_id};
      continue;
    }
    if (name.size() != base.size() + 2 || name.substr(0, base.size()) != base || name[base.size()] != '-') continue;
    const int r = name.back() - '0';
    if (r < 1 || r > s.instances()) continue;
    return Instance{&s, std::string(name), r, s.participant_id < 0 ? -1 : s.participant_id + r - 1};
  }
  return std::nullopt;
}

const Service* service_of_executable(std::string_view executable) {
  for (const auto& s : kServices)
    if (executable == s.executable) return &s;
  return nullptr;
}

std::optional<int> participant_id(std::string_view participant_name) {
  constexpr std::string_view prefix = "tsmpc-";
  if (participant_name.substr(0, prefix.size()) != prefix) return std::nullopt;
  const auto i = instance(participant_name.substr(prefix.size()));
  if (!i || i->participant_id < 0) return std::nullopt;
  return i->participant_id;
}

int loop_readers(std::string_view topic) {
  return count_loop_instances([&](const Service& s) { return s.reads_topic(topic); });
}
int loop_writers(std::string_view topic) {
  return count_loop_instances([&](const Service& s) { return s.writes_topic(topic); });
}

std::vector<std::string> ready_wait_list(std::string_view service) {
  std::vector<std::string> out;
  for (const auto& i : instances(Role::loop))
    if (service != i.service->name) out.push_back(i.name);
  return out;
}

std::string join(const std::vector<std::string>& names, std::string_view separator) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : std::string(separator)) + n;
  return out;
}

const Service* loop_writer(std::string_view topic) {
  if (!is_guarded_topic(topic)) return nullptr;
  for (const auto& s : kServices)
    if (s.role == Role::loop && s.writes_topic(topic)) return &s;
  return nullptr;
}

bool is_loop_topic(std::string_view topic) { return contains(kLoopTopics, topic); }
bool is_guarded_topic(std::string_view topic) { return contains(kGuardedTopics, topic); }

std::string region_partition(int region) { return "region-" + std::to_string(region); }

std::vector<std::string> region_partitions() {
  std::vector<std::string> v;
  for (int r = 1; r <= kRegions; ++r) v.push_back(region_partition(r));
  return v;
}

std::vector<Grant> grants() {
  std::vector<Grant> out;
  for (const auto& i : all_instances()) {
    Grant g{i.name, {}, {}};
    for (const char* t : i.service->writes)
      g.publish.push_back({t, t == kRegionKeyed && i.region > 0 ? std::vector<std::string>{region_partition(i.region)}
                                                                : std::vector<std::string>{}});
    for (const char* t : i.service->reads)
      g.subscribe.push_back({t, t == kRegionKeyed ? region_partitions() : std::vector<std::string>{}});
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace tsmpc::deploy
