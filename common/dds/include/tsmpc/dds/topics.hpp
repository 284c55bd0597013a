#pragma once
// Topic names and the type <-> PubSubType mapping. One place for every topic of the system.
#include <tsmpc.h>
#include <tsmpcPubSubTypes.h>

#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include "control/dimensions.hpp"

namespace tsmpc::dds {

namespace topic {
inline constexpr const char* plant_state = "tsmpc/plant_state";
inline constexpr const char* membership = "tsmpc/membership";
inline constexpr const char* local_control = "tsmpc/local_control";
inline constexpr const char* command = "tsmpc/command";
inline constexpr const char* controller_config = "tsmpc/controller_config";
inline constexpr const char* run_event = "tsmpc/run_event";
// RunEvent samples of the per-step kinds (is_diagnostic): read by the recorder and tools only.
inline constexpr const char* run_diagnostic = "tsmpc/run_diagnostic";
inline constexpr const char* run_info = "tsmpc/run_info";
inline constexpr const char* admin_request = "tsmpc/admin_request";  // tsmpcctl, swap, standby
inline constexpr const char* admin_reply = "tsmpc/admin_reply";
}  // namespace topic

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
