#pragma once
// Which writers the system obeys on its loop topics (docs/topics.md, "Who is obeyed (admission)").
//
// Every tsmpc participant announces itself in its USER_DATA: the service it runs and the
// deployment it belongs to (qos::TrustSettings::deployment: --deployment or TSMPC_DEPLOYMENT,
// set per launch by tsmpc-launch and scripts/run-system.sh). A reader on a loop topic admits a sample only when the participant of
// its writer announced the service that writes that topic (plant_state: plant, membership:
// estimator, command: blender, local_control of region N: mpc-worker-N; loop_batch: recorder) in the reader's own
// deployment and, once the reader is bound to a writer participant (the READY protocol, or the
// first valid sample), only that participant while it is alive.
//
// Plain mode: this guards against mistakes (a second deployment, a stray tool, a test program
// on the same domain); anyone who forges the announcement gets through. Only DDS Security
// (permissions bound to authenticated identities) stops a forger.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "deploy/deployment.hpp"

namespace tsmpc::dds::admission {

struct Announcement {
  std::string service;     // "plant", "mpc-worker-2", "tsmpcctl-123", ...
  std::string deployment;  // the deployment token ("" = none)
  bool operator==(const Announcement& o) const { return service == o.service && deployment == o.deployment; }
};

// USER_DATA bytes: "tsmpc/1 service=<s> deployment=<d>" (printable, readable in any DDS tool).
std::vector<uint8_t> encode(const Announcement& a);
// nullopt when the bytes are not a tsmpc announcement (a foreign participant).
std::optional<Announcement> decode(const std::vector<uint8_t>& user_data);

// The announcement of a participant created here: the service is the participant name without
// its "tsmpc-" prefix.
Announcement own(const std::string& participant_name, const std::string& deployment);

// The service that writes `topic`; region = LocalControl's key. nullopt: a topic anyone may write
// (the services check those samples' contents).
std::optional<std::string> expected_writer(const std::string& topic, int region = 0);
// A topic with one writer obeyed (deploy::kGuardedTopics: the loop's, and the recorder's batches).
bool is_guarded(const std::string& topic);
// Services that only observe the run (the bridge): their readers never count towards a start-up
// (Writer::matched_in_deployment), so a run neither waits for them nor starts on their account.
bool is_observer(const std::string& service);

enum class Verdict {
  admitted,
  not_announced,     // the writer's participant announced nothing tsmpc (or is unknown)
  wrong_service,     // announced another service (e.g. a tool writing commands)
  wrong_region,      // an mpc-worker speaking for another region
  other_deployment,  // the right service of another deployment
  not_bound,         // the right service, but the reader is bound to another live participant
};
const char* to_string(Verdict v);

// The verdict on a sample of `topic` whose writer's participant announced `announced` (nullopt:
// nothing). `own_deployment`: the reader's deployment; `regions`: its model's vertices (a region
// beyond them is left to the services' validation, which refuses the sample by name).
Verdict judge(const std::string& topic, int region, const std::optional<Announcement>& announced,
              const std::string& own_deployment, int regions = deploy::kMaxRegions);

}  // namespace tsmpc::dds::admission
