#include <tsmpc/dds/admission.hpp>

#include <sstream>

#include <tsmpc/dds/topics.hpp>

#include "deploy/deployment.hpp"

namespace tsmpc::dds::admission {
namespace {

constexpr const char* kMagic = "tsmpc/1";

std::string field(const std::string& text, const std::string& key) {
  std::istringstream in(text);
  std::string tok;
  while (in >> tok)
    if (tok.rfind(key + "=", 0) == 0) return tok.substr(key.size() + 1);
  return {};
}

// An instance of the per-region service that writes local_control ("mpc-worker-N", N in
// 1..kMaxRegions: the reader does not need the deployment's V to judge a name).
bool is_region_writer(const std::string& service) {
  const auto i = deploy::parse_instance(service);
  return i && i->region > 0 && i->service == deploy::loop_writer(topic::local_control);
}

}  // namespace

std::vector<uint8_t> encode(const Announcement& a) {
  // Spaces separate the fields, so none inside them (service names and tokens have none).
  auto clean = [](std::string s) {
    for (char& c : s)
      if (c == ' ' || c == '=') c = '_';
    return s;
  };
  const std::string text = std::string(kMagic) + " service=" + clean(a.service) + " deployment=" + clean(a.deployment);
  return {text.begin(), text.end()};
}

std::optional<Announcement> decode(const std::vector<uint8_t>& user_data) {
  const std::string text(user_data.begin(), user_data.end());
  if (text.rfind(std::string(kMagic) + " ", 0) != 0) return std::nullopt;
  Announcement a{field(text, "service"), field(text, "deployment")};
  if (a.service.empty()) return std::nullopt;
  return a;
}

Announcement own(const std::string& participant_name, const std::string& deployment) {
  const std::string prefix = "tsmpc-";
  std::string service = participant_name.rfind(prefix, 0) == 0 ? participant_name.substr(prefix.size()) : participant_name;
  return {service, deployment};
}

std::optional<std::string> expected_writer(const std::string& topic, int region) {
  const deploy::Service* s = deploy::loop_writer(topic);
  if (!s) return std::nullopt;
  return s->per_region ? std::string(s->name) + "-" + std::to_string(region) : std::string(s->name);
}

bool is_guarded(const std::string& topic) { return deploy::is_guarded_topic(topic); }

bool is_observer(const std::string& service) {
  const auto i = deploy::parse_instance(service);
  return i && i->service->role == deploy::Role::observer;
}

const char* to_string(Verdict v) {
  switch (v) {
    case Verdict::admitted: return "admitted";
    case Verdict::not_announced: return "its participant announces no tsmpc service";
    case Verdict::wrong_service: return "its participant's service does not write this topic";
    case Verdict::wrong_region: return "its worker speaks for another region";
    case Verdict::other_deployment: return "its participant belongs to another deployment";
    case Verdict::not_bound: return "this reader is bound to another live participant of that service";
  }
  return "unknown";
}

Verdict judge(const std::string& topic, int region, const std::optional<Announcement>& announced,
              const std::string& own_deployment, int regions) {
  if (!is_guarded(topic)) return Verdict::admitted;
  if (!announced) return Verdict::not_announced;
  if (topic == topic::local_control) {
    if (!is_region_writer(announced->service)) return Verdict::wrong_service;
    // region 0: at discovery, before any sample says which region it speaks for. A region out of
    // 1..V is left to the services' validation, which refuses the sample as invalid.
    if (region >= 1 && region <= regions && announced->service != *expected_writer(topic, region))
      return Verdict::wrong_region;
  } else if (announced->service != *expected_writer(topic, region)) {
    return Verdict::wrong_service;
  }
  if (announced->deployment != own_deployment) return Verdict::other_deployment;
  return Verdict::admitted;
}

}  // namespace tsmpc::dds::admission
