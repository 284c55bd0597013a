#pragma once
// The order in which the bridge forwards a loop batch's samples: a batch holds one array per loop
// topic, each in the order the recorder received its samples; merged by receive time, so that a
// client's drop-oldest queues keep the newest samples of every topic, not the last topic's of the
// batch. No DDS code: the receive times are passed in.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tsmpc::view {

struct ArrayIndex {
  std::size_t array = 0;
  std::size_t index = 0;
  bool operator==(const ArrayIndex&) const = default;
};

// Every element of `times` (arrays each in receive order) once, by receive time; on equal times the
// lower array first (the batch's order: states, memberships, local controls, commands).
std::vector<ArrayIndex> receive_order(const std::vector<std::vector<int64_t>>& times);

}  // namespace tsmpc::view
