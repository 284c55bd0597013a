#include <tsmpc/dds/region_partitions.hpp>

#include <cstdio>

#include "deploy/deployment.hpp"
#include "deploy/log_rate.hpp"

namespace tsmpc::dds {

bool RegionPartitions::allowed(const Guid& writer, int region) {
  const std::string partition = deploy::region_partition(region);
  const auto in = peers_.writes_in(writer, partition);
  if (in.value_or(false)) return true;
  // Fast DDS 2.9 can deliver a matched writer's first samples before it reports the writer to the
  // participant listener: its partition is unknown then, and the admission that follows decides.
  if (!in) {
    unknown_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  const uint64_t n = refusals_.fetch_add(1, std::memory_order_relaxed) + 1;
  if (deploy::worth_logging(n))
    std::fprintf(stderr,
                 "tsmpc dds security: refused a LocalControl sample for region %d: its writer does not publish in "
                 "partition %s [%llu refused]\n",
                 region, partition.c_str(), static_cast<unsigned long long>(n));
  return false;
}

}  // namespace tsmpc::dds
