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

/// The most regions a deployment has: one mpc-worker instance per vertex of the model it flies,
/// and a model has at most 64 vertices (model/limits.hpp, the IDL's MAX_VERTICES).
inline constexpr int kMaxRegions = 64;
/// Participant ids 0..kMaxRegions + 3 are the loop instances' (plant 0, estimator 1, workers
/// 2..V+1, blender V+2, recorder V+3); the extra ids (dds/qos.hpp) start above them.
inline constexpr int kMaxLoopParticipantId = kMaxRegions + 3;

enum class Role {
  loop,      ///< a process of the control loop: started with the deployment, the plant waits for its READY, its readers count at start-up
  observer,  ///< reads the run (the bridge, optional): nothing waits for it and its readers never count at start-up
  tool,      ///< joins a running deployment on demand (tsmpcctl): not started with it
};

struct Service {
  const char* name;        ///< participant "tsmpc-<name>", announced service, security identity, READY source; per region: "<name>-<region>"
  const char* executable;  ///< its program
  Role role;               ///< what the start-up does with it
  bool per_region;         ///< one instance per region (instance r serves region r, 1..V), else one instance
  int id_rank;             ///< place in the participant id order (ids follow the instances of lower ranks); -1: no fixed id
  std::span<const char* const> writes;  ///< the topics it publishes
  std::span<const char* const> reads;   ///< the topics it subscribes to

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

// In start order: the plant last, once everything it waits for runs. The id ranks give plant 0,
// estimator 1, mpc-worker-r 1 + r, blender V + 2, recorder V + 3 (V = 4: blender 6, recorder 7).
inline constexpr Service kServices[] = {
    {"recorder", "tsmpc-recorder", Role::loop, false, 4, detail::kRecorderWrites, detail::kRecorderReads},
    {"estimator", "tsmpc-estimator", Role::loop, false, 1, detail::kEstimatorWrites, detail::kEstimatorReads},
    {"mpc-worker", "tsmpc-mpc-worker", Role::loop, true, 2, detail::kWorkerWrites, detail::kWorkerReads},
    {"blender", "tsmpc-blender", Role::loop, false, 3, detail::kBlenderWrites, detail::kBlenderReads},
    {"plant", "tsmpc-plant", Role::loop, false, 0, detail::kPlantWrites, detail::kPlantReads},
    {"bridge", "tsmpc-bridge", Role::observer, false, -1, detail::kBridgeWrites, detail::kBridgeReads},
    {"tsmpcctl", "tsmpcctl", Role::tool, false, -1, detail::kCtlWrites, detail::kCtlReads},
};

// One process of the deployment: a service's instance.
struct Instance {
  const Service* service;  ///< its row of kServices
  std::string name;        ///< "plant", "mpc-worker-3"
  int region;              ///< 1..V for a per-region service, else 0
  int participant_id;      ///< -1: none fixed
};

// The service of `executable` ("tsmpc-mpc-worker"), or nullptr.
const Service* service_of_executable(std::string_view executable);
// The service and region an instance name stands for, for any number of regions up to
// kMaxRegions ("mpc-worker-16": mpc-worker, 16; "plant": plant, 0), without a participant id;
// nullopt for a name of no instance. What admission and security read from a peer's name.
std::optional<Instance> parse_instance(std::string_view name);
std::string join(const std::vector<std::string>& names, std::string_view separator = ",");

struct Grant;

// The deployment of a model with V vertices: V regions, one mpc-worker per region. Everything
// that counts instances (start-up waits, participant ids, grants) follows from V.
class Deployment {
 public:
  // Throws std::invalid_argument naming V unless 1 <= V <= kMaxRegions.
  explicit Deployment(int regions);
  int regions() const { return regions_; }
  int instances(const Service& s) const { return s.per_region ? regions_ : 1; }

  // The instances of the services of `role`, in start order.
  std::vector<Instance> instances(Role role) const;
  // Every instance of every service, in start order (tools last).
  std::vector<Instance> all_instances() const;
  // The instance called `name` ("mpc-worker-3"), or nullopt (also for a region above V).
  std::optional<Instance> instance(std::string_view name) const;
  // The participant id of the participant called "tsmpc-<instance>", nullopt for any other.
  std::optional<int> participant_id(std::string_view participant_name) const;

  // How many instances of loop services read / write `topic`: what a writer of it waits for at
  // start-up, and what a reader of it does.
  int loop_readers(std::string_view topic) const;
  int loop_writers(std::string_view topic) const;
  // The loop instances whose READY `service` waits for: every loop instance but its own.
  std::vector<std::string> ready_wait_list(std::string_view service) const;

  // The partitions of every region (region_partition below).
  std::vector<std::string> region_partitions() const;
  // One grant per instance of every service, derived from the topics each writes and reads.
  std::vector<Grant> grants() const;

 private:
  int first_id(const Service& s) const;
  int regions_;
};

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

}  // namespace tsmpc::deploy
