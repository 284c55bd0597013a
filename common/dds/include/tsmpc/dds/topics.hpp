#pragma once
// The topics' types: the IDL type <-> PubSubType mapping of every topic (names: deploy/topics.hpp).
#include <tsmpc.h>
#include <tsmpcPubSubTypes.h>

#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include "deploy/topics.hpp"
#include "model/limits.hpp"

namespace tsmpc::dds {

namespace topic = ::tsmpc::deploy::topic;  // the names (common/deploy, below this layer and common/loop)

// The IDL's sequence bounds are the model files' limits, so every model that loads fits a sample.
static_assert(tsmpc::msg::MAX_STATES == tsmpc::model::kMaxStates);
static_assert(tsmpc::msg::MAX_INPUTS == tsmpc::model::kMaxInputs);
static_assert(tsmpc::msg::MAX_OUTPUTS == tsmpc::model::kMaxOutputs);
static_assert(tsmpc::msg::MAX_PREMISES == tsmpc::model::kMaxPremises);
static_assert(tsmpc::msg::MAX_VERTICES == tsmpc::model::kMaxVertices);
static_assert(tsmpc::msg::MAX_VERTICES <= 64, "Command.regions_mask holds one bit per vertex");

template <class T>
struct TypeTraits;

#define TSMPC_DDS_TYPE(T, TOPIC)                                  \
  template <>                                                     \
  struct TypeTraits<tsmpc::msg::T> {                              \
    using PubSubType = tsmpc::msg::T##PubSubType;                 \
    static constexpr const char* topic_name = TOPIC;              \
  };

TSMPC_DDS_TYPE(PlantState, topic::plant_state)
TSMPC_DDS_TYPE(Membership, topic::membership)
TSMPC_DDS_TYPE(LocalControl, topic::local_control)
TSMPC_DDS_TYPE(Command, topic::command)
TSMPC_DDS_TYPE(ControllerConfig, topic::controller_config)
TSMPC_DDS_TYPE(RunEvent, topic::run_event)
TSMPC_DDS_TYPE(RunInfo, topic::run_info)
TSMPC_DDS_TYPE(AdminRequest, topic::admin_request)
TSMPC_DDS_TYPE(AdminReply, topic::admin_reply)
TSMPC_DDS_TYPE(LoopBatch, topic::loop_batch)
#undef TSMPC_DDS_TYPE

const char* to_string(tsmpc::msg::RunEventKind kind);
// The last RunEventKind: the kinds are 0..kLastRunEventKind.
inline constexpr tsmpc::msg::RunEventKind kLastRunEventKind = tsmpc::msg::RunEventKind::EVENT_WRITER_LOST;
// Per-step diagnostics (deadline_miss, late_sample, refused_message, outside_region, degraded):
// up to a few per period, so they go to topic::run_diagnostic, which no service reads. The
// control events (start, stop, ready, fault, controller_change) stay on topic::run_event, which
// every service reads: at 1 ms, one event per miss delivered to all nine readers was itself the
// load that made the loop miss (docs/operations.md, "Soak").
bool is_diagnostic(tsmpc::msg::RunEventKind kind);
const char* to_string(tsmpc::msg::Method method);

}  // namespace tsmpc::dds
