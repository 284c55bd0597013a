#pragma once
// A recorded run as the DDS samples it was made of: every row of the run database rebuilt as
// the typed message it was recorded from, with its times. The MCAP export serializes them and
// tsmpc-replay publishes them.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <tsmpc.h>

#include "recording/run_db.hpp"

namespace tsmpc::mcap {

using Sample = std::variant<msg::ControllerConfig, msg::PlantState, msg::Membership, msg::LocalControl, msg::Command,
                            msg::RunEvent>;

struct TimedSample {
  std::int64_t log_ns = 0;      // the recorder's receive time, ns since the Unix epoch (see RunSamples)
  std::int64_t publish_ns = 0;  // the writer's source timestamp; = log_ns when the row has none
  bool recorded = false;        // the times are the recorder's; false: reconstructed from the step
  const char* topic = nullptr;  // the DDS topic (dds::topic::...)
  Sample sample;
};

// Rows without recorded times (in-process tools, files before schema version 3, controller
// configurations, the recorder's own events) get log_ns = the time of their step: the recorded
// plant state of that step if any, else started_at + step * Ts.
struct RunSamples {
  msg::RunInfo info;                  // rebuilt from the runs row and its configuration
  std::int64_t info_ns = 0;           // its log time: the earliest of started_at and every sample
  std::vector<TimedSample> samples;   // by log time; equal times in the loop's order (state, membership,
                                      // local controls, command, events)
  std::size_t recorded = 0;           // samples whose times the recorder stored
  double ts = 0;                      // the run's sample time, s
  std::vector<std::string> left_out;  // rows no message can carry (the recorder's verdict events, whose kind
                                      // is no RunEventKind; a text beyond its IDL bound), one line each
};

// Throws std::runtime_error naming the database and run when the run is unknown or has no
// sample time (neither Ts in its configuration nor two plant states) or an unreadable started_at.
RunSamples run_samples(const recording::RunReader& reader, const std::string& run_id);

// Parses the run database's ISO 8601 UTC times ("2024-05-01T12:00:00.123Z", fraction optional)
// to ns since the Unix epoch; nullopt when it is not one.
std::optional<std::int64_t> parse_utc_ns(const std::string& iso);

}  // namespace tsmpc::mcap
