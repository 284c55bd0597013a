#pragma once
// The deployment described once: its services, how many instances of each, their participant ids,
// the topics each one writes and reads, and what the start-up derives from that (whose READY the
// plant waits for, how many readers and writers an endpoint waits for). The services' defaults,
// the participant ids, admission, the security grants and the tests' deployment come from here;
// deploy/compose.yaml and deploy/security/init.sh are checked against it (tests/deploy).
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "deploy/topics.hpp"

namespace tsmpc::deploy {

/// The deployment's regions: one mpc-worker instance per vertex of the model it flies (the
/// services refuse a model with another number of vertices).
inline constexpr int kRegions = 4;

enum class Role {
  loop,      ///< a process of the control loop: started with the deployment, the plant waits for its READY, its readers count at start-up
  observer,  ///< reads the run (the bridge, optional): nothing waits for it and its readers never count at start-up
  tool,      ///< joins a running deployment on demand (tsmpcctl): not started with it
};

struct Service {
  const char* name;        ///< participant "tsmpc-<name>", announced service, security identity, READY source; per region: "<name>-<region>"
  const char* executable;  ///< its program
  Role role;               ///< what the start-up does with it
  bool per_region;         ///< one instance per region (instance r serves region r, 1..kRegions), else one instance
  int participant_id;      ///< participant id (ports) of its first instance (region r: + r - 1); -1: none fixed (an extra id)
  std::span<const char* const> writes;  ///< the topics it publishes
  std::span<const char* const> reads;   ///< the topics it subscribes to

  int instances() const { return per_region ? kRegions : 1; }
  bool writes_topic(std::string_view topic) const;
  bool reads_topic(std::string_view topic) const;
};

namespace detail {
using namespace topic;
inline constexpr const char* kRecorderWrites[] = {run_event, run_diagnostic, loop_batch};
inline constexpr const char* kRecorderReads[] = {plant_state, membership, local_control,  command,
                                                 controller_config, run_event, run_diagnostic, run_info};
inline constexpr const char* kEstimatorWrites[] = {membership, run_event, run_diagnostic};
inline constexpr const char* kEstimatorReads[] = {plant_state, run_event};
inline constexpr const char* kWorkerWrites[] = {local_control, controller_config, run_event,
                                                run_diagnostic, admin_request,  admin_reply};
inline constexpr const char* kWorkerReads[] = {plant_state, run_event, admin_request, admin_reply};
inline constexpr const char* kBlenderWrites[] = {command, run_event, run_diagnostic, admin_request, admin_reply};
inline constexpr const char* kBlenderReads[] = {membership, local_control, run_event, admin_request, admin_reply};
inline constexpr const char* kPlantWrites[] = {plant_state, run_info, run_event, run_diagnostic};
inline constexpr const char* kPlantReads[] = {command, run_event};
inline constexpr const char* kBridgeWrites[] = {run_event, run_diagnostic};  // its READY and intrusion events
// The loop's samples through the recorder's batches, the rest from their writers.
inline constexpr const char* kBridgeReads[] = {loop_batch, controller_config, run_event, run_diagnostic,
                                               run_info,   admin_request,     admin_reply};
inline constexpr const char* kCtlWrites[] = {admin_request};
inline constexpr const char* kCtlReads[] = {admin_reply, run_event, run_info};
}  // namespace detail

// In start order: the plant last, once everything it waits for runs.
inline constexpr Service kServices[] = {
    {"recorder", "tsmpc-recorder", Role::loop, false, 7, detail::kRecorderWrites, detail::kRecorderReads},
    {"estimator", "tsmpc-estimator", Role::loop, false, 1, detail::kEstimatorWrites, detail::kEstimatorReads},
    {"mpc-worker", "tsmpc-mpc-worker", Role::loop, true, 2, detail::kWorkerWrites, detail::kWorkerReads},
    {"blender", "tsmpc-blender", Role::loop, false, 6, detail::kBlenderWrites, detail::kBlenderReads},
    {"plant", "tsmpc-plant", Role::loop, false, 0, detail::kPlantWrites, detail::kPlantReads},
    {"bridge", "tsmpc-bridge", Role::observer, false, -1, detail::kBridgeWrites, detail::kBridgeReads},
    {"tsmpcctl", "tsmpcctl", Role::tool, false, -1, detail::kCtlWrites, detail::kCtlReads},
};

// One process of the deployment: a service's instance.
struct Instance {
  const Service* service;  ///< its row of kServices
  std::string name;        ///< "plant", "mpc-worker-3"
  int region;              ///< 1..kRegions for a per-region service, else 0
  int participant_id;      ///< -1: none fixed
};

// The instances of the services of `role`, in start order.
std::vector<Instance> instances(Role role);
// Every instance of every service, in start order (tools last).
std::vector<Instance> all_instances();
// The instance called `name` ("mpc-worker-3"), or nullopt.
std::optional<Instance> instance(std::string_view name);
// The service of `executable` ("tsmpc-mpc-worker"), or nullptr.
const Service* service_of_executable(std::string_view executable);

// The participant id of the participant called "tsmpc-<instance>", nullopt for any other.
std::optional<int> participant_id(std::string_view participant_name);

// How many instances of loop services read / write `topic`: what a writer of it waits for at
// start-up, and what a reader of it does.
int loop_readers(std::string_view topic);
int loop_writers(std::string_view topic);
// The loop instances whose READY `service` waits for: every loop instance but its own.
std::vector<std::string> ready_wait_list(std::string_view service);
std::string join(const std::vector<std::string>& names, std::string_view separator = ",");

// The loop service that writes `topic` (admission: the only one obeyed on it), nullptr for a topic
// anyone may write.
const Service* loop_writer(std::string_view topic);
// The topics of the control loop.
inline constexpr const char* kLoopTopics[] = {topic::plant_state, topic::membership, topic::local_control,
                                              topic::command};
bool is_loop_topic(std::string_view topic);
// The topics on which readers obey only the one service that writes it (admission): the loop's,
// and the recorder's batches of them.
inline constexpr const char* kGuardedTopics[] = {topic::plant_state, topic::membership, topic::local_control,
                                                 topic::command, topic::loop_batch};
bool is_guarded_topic(std::string_view topic);

// Partitions of the secure mode: a per-region writer of local_control publishes in its region's
// partition only, its readers subscribe to every region's (DDS permissions cannot restrict a key).
std::string region_partition(int region);
std::vector<std::string> region_partitions();

// What an identity may publish or subscribe to (DDS Security permissions): one rule per topic.
struct Rule {
  std::string topic;                    ///< topic name
  std::vector<std::string> partitions;  ///< empty: the default partition
};
struct Grant {
  std::string identity;            ///< the instance name (certificate CN)
  std::vector<Rule> publish;       ///< in kServices' topic order
  std::vector<Rule> subscribe;     ///< in kServices' topic order
};
// One grant per instance of every service, derived from the topics each writes and reads.
std::vector<Grant> grants();

}  // namespace tsmpc::deploy
