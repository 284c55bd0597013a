#include <tsmpc/dds/admission.hpp>

#include <cstdlib>
#include <sstream>

#include <tsmpc/dds/topics.hpp>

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

// "mpc-worker-N" with N in 1..kRegions.
bool is_worker(const std::string& service) {
  const std::string prefix = "mpc-worker-";
  if (service.rfind(prefix, 0) != 0 || service.size() != prefix.size() + 1) return false;
  const char n = service.back();
  return n >= '1' && n <= static_cast<char>('0' + kRegions);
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

std::string deployment_from_env() {
  const char* d = std::getenv("TSMPC_DEPLOYMENT");
  return d ? std::string(d) : std::string();
}

Announcement own(const std::string& participant_name) {
  const std::string prefix = "tsmpc-";
  std::string service = participant_name.rfind(prefix, 0) == 0 ? participant_name.substr(prefix.size()) : participant_name;
  return {service, deployment_from_env()};
}

std::optional<std::string> expected_writer(const std::string& topic, int region) {
  if (topic == topic::plant_state) return std::string("plant");
  if (topic == topic::membership) return std::string("estimator");
  if (topic == topic::command) return std::string("blender");
  if (topic == topic::local_control) return "mpc-worker-" + std::to_string(region);
  return std::nullopt;
}

bool is_loop_topic(const std::string& topic) { return expected_writer(topic).has_value(); }

bool is_observer(const std::string& service) { return service == "bridge"; }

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
              const std::string& own_deployment) {
  if (!is_loop_topic(topic)) return Verdict::admitted;
  if (!announced) return Verdict::not_announced;
  if (topic == topic::local_control) {
    if (!is_worker(announced->service)) return Verdict::wrong_service;
    // region 0: at discovery, before any sample says which region it speaks for. A region out of
    // 1..kRegions is left to the services' validation, which refuses the sample as invalid.
    if (region >= 1 && region <= kRegions && announced->service != *expected_writer(topic, region))
      return Verdict::wrong_region;
  } else if (announced->service != *expected_writer(topic, region)) {
    return Verdict::wrong_service;
  }
  if (announced->deployment != own_deployment) return Verdict::other_deployment;
  return Verdict::admitted;
}

}  // namespace tsmpc::dds::admission
