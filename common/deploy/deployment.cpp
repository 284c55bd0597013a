#include "deploy/deployment.hpp"

#include <algorithm>
#include <charconv>
#include <stdexcept>

namespace tsmpc::deploy {
namespace {

// Fast DDS's default port mapping gives a participant id the ports 7400 + 250 d + 10/11 + 2 id:
// ids up to 119 stay below the next domain's ports.
static_assert(kMaxLoopParticipantId <= 119, "the loop's participant ids must fit one domain's ports");

bool contains(std::span<const char* const> topics, std::string_view t) {
  return std::any_of(topics.begin(), topics.end(), [&](const char* x) { return t == x; });
}

// "16" -> 16; nullopt for anything but a decimal number in 1..kMaxRegions without a leading zero.
std::optional<int> parse_region(std::string_view digits) {
  if (digits.empty() || digits.front() == '0') return std::nullopt;
  int r = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), r);
  if (ec != std::errc() || end != digits.data() + digits.size() || r < 1 || r > kMaxRegions) return std::nullopt;
  return r;
}

// LocalControl is keyed by region, and DDS permissions cannot restrict a key: partitions do.
constexpr std::string_view kRegionKeyed = topic::local_control;

}  // namespace

bool Service::writes_topic(std::string_view topic) const { return contains(writes, topic); }
bool Service::reads_topic(std::string_view topic) const { return contains(reads, topic); }

const Service* service_of_executable(std::string_view executable) {
  for (const auto& s : kServices)
    if (executable == s.executable) return &s;
  return nullptr;
}

std::optional<Instance> parse_instance(std::string_view name) {
  // Parsed, not looked up in a list: admission asks on the readers' taking path.
  for (const auto& s : kServices) {
    const std::string_view base = s.name;
    if (!s.per_region) {
      if (name == base) return Instance{&s, std::string(name), 0, -1};
      continue;
    }
    if (name.size() <= base.size() + 1 || name.substr(0, base.size()) != base || name[base.size()] != '-') continue;
    if (const auto r = parse_region(name.substr(base.size() + 1))) return Instance{&s, std::string(name), *r, -1};
  }
  return std::nullopt;
}

std::string join(const std::vector<std::string>& names, std::string_view separator) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : std::string(separator)) + n;
  return out;
}

Deployment::Deployment(int regions) : regions_(regions) {
  if (regions < 1 || regions > kMaxRegions)
    throw std::invalid_argument("a deployment has 1.." + std::to_string(kMaxRegions) +
                                " regions (one worker per vertex of the model), not " + std::to_string(regions));
}

int Deployment::first_id(const Service& s) const {
  if (s.id_rank < 0) return -1;
  int id = 0;
  for (const auto& o : kServices)
    if (o.id_rank >= 0 && o.id_rank < s.id_rank) id += instances(o);
  return id;
}

std::vector<Instance> Deployment::instances(Role role) const {
  std::vector<Instance> out;
  for (const auto& s : kServices) {
    if (s.role != role) continue;
    const int id = first_id(s);
    if (!s.per_region) {
      out.push_back({&s, s.name, 0, id});
      continue;
    }
    for (int r = 1; r <= regions_; ++r)
      out.push_back({&s, std::string(s.name) + "-" + std::to_string(r), r, id < 0 ? -1 : id + r - 1});
  }
  return out;
}

std::vector<Instance> Deployment::all_instances() const {
  std::vector<Instance> out;
  for (Role r : {Role::loop, Role::observer, Role::tool})
    for (auto& i : instances(r)) out.push_back(std::move(i));
  return out;
}

std::optional<Instance> Deployment::instance(std::string_view name) const {
  auto i = parse_instance(name);
  if (!i || i->region > regions_) return std::nullopt;
  const int id = first_id(*i->service);
  i->participant_id = id < 0 ? -1 : id + std::max(i->region, 1) - 1;
  return i;
}

std::optional<int> Deployment::participant_id(std::string_view participant_name) const {
  constexpr std::string_view prefix = "tsmpc-";
  if (participant_name.substr(0, prefix.size()) != prefix) return std::nullopt;
  const auto i = instance(participant_name.substr(prefix.size()));
  if (!i || i->participant_id < 0) return std::nullopt;
  return i->participant_id;
}

int Deployment::loop_readers(std::string_view topic) const {
  int n = 0;
  for (const auto& s : kServices)
    if (s.role == Role::loop && s.reads_topic(topic)) n += instances(s);
  return n;
}

int Deployment::loop_writers(std::string_view topic) const {
  int n = 0;
  for (const auto& s : kServices)
    if (s.role == Role::loop && s.writes_topic(topic)) n += instances(s);
  return n;
}

std::vector<std::string> Deployment::ready_wait_list(std::string_view service) const {
  std::vector<std::string> out;
  for (const auto& i : instances(Role::loop))
    if (service != i.service->name) out.push_back(i.name);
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

std::vector<std::string> Deployment::region_partitions() const {
  std::vector<std::string> v;
  for (int r = 1; r <= regions_; ++r) v.push_back(region_partition(r));
  return v;
}

std::vector<Grant> Deployment::grants() const {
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
