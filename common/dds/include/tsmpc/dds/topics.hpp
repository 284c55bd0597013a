#pragma once
// The topics' types: the IDL type <-> PubSubType mapping of every topic (names: deploy/topics.hpp).
#include <tsmpc.h>
#include <tsmpcPubSubTypes.h>

#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include "control/dimensions.hpp"
#include "deploy/topics.hpp"

namespace tsmpc::dds {

namespace topic = ::tsmpc::deploy::topic;  // the names (common/deploy, below this layer and common/loop)

using control::kNu;
using control::kNx;
using control::kNy;
using control::kRegions;

// The IDL's arrays have the problem's dimensions.
namespace detail {
template <class A>
inline constexpr std::size_t extent_of = std::tuple_size_v<std::remove_cvref_t<A>>;
}  // namespace detail
static_assert(detail::extent_of<decltype(std::declval<msg::PlantState&>().x())> == kNx);
static_assert(detail::extent_of<decltype(std::declval<msg::PlantState&>().x_true())> == kNx);
static_assert(detail::extent_of<decltype(std::declval<msg::PlantState&>().u_prev())> == kNu);
static_assert(detail::extent_of<decltype(std::declval<msg::PlantState&>().y_des())> == kNy);
static_assert(detail::extent_of<decltype(std::declval<msg::Membership&>().mu())> == kRegions);
static_assert(detail::extent_of<decltype(std::declval<msg::LocalControl&>().u())> == kNu);
static_assert(detail::extent_of<decltype(std::declval<msg::Command&>().u())> == kNu);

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
// Per-step diagnostics (deadline_miss, late_sample, refused_message, outside_region, degraded):
// up to a few per period, so they go to topic::run_diagnostic, which no service reads. The
// control events (start, stop, ready, fault, controller_change) stay on topic::run_event, which
// every service reads: at 1 ms, one event per miss delivered to all nine readers was itself the
// load that made the loop miss (docs/operations.md, "Soak").
bool is_diagnostic(tsmpc::msg::RunEventKind kind);
const char* to_string(tsmpc::msg::Method method);

}  // namespace tsmpc::dds
