#pragma once
// Secure mode: an mpc-worker-N identity writes LocalControl in partition region-N only, the only
// one its permissions allow (security.hpp), so a LocalControl sample whose region is not its
// writer's partition is dropped here. No DDS entity in it: the partitions are discovery's
// (PeerTable).
#include <atomic>
#include <cstdint>

#include <tsmpc/dds/peer_table.hpp>

namespace tsmpc::dds {

class RegionPartitions {
 public:
  explicit RegionPartitions(const PeerTable& peers) : peers_(peers) {}
  // True when `writer` publishes in `region`'s partition, or when discovery has not reported its
  // partitions yet (counted in unknown(); admission then decides: its authenticated participant
  // must announce mpc-worker-<region>). False, counted and logged (rate-limited) when it publishes
  // in another partition.
  bool allowed(const Guid& writer, int region);
  uint64_t refusals() const { return refusals_.load(std::memory_order_relaxed); }
  uint64_t unknown() const { return unknown_.load(std::memory_order_relaxed); }

 private:
  const PeerTable& peers_;
  std::atomic<uint64_t> refusals_{0};
  std::atomic<uint64_t> unknown_{0};
};

}  // namespace tsmpc::dds
