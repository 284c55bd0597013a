#include "view/receive_order.hpp"

namespace tsmpc::view {

std::vector<ArrayIndex> receive_order(const std::vector<std::vector<int64_t>>& times) {
  std::vector<ArrayIndex> order;
  std::size_t total = 0;
  for (const auto& a : times) total += a.size();
  order.reserve(total);
  std::vector<std::size_t> next(times.size(), 0);
  while (order.size() < total) {
    std::size_t first = times.size();  // the array whose next element is the earliest
    for (std::size_t a = 0; a < times.size(); ++a)
      if (next[a] < times[a].size() && (first == times.size() || times[a][next[a]] < times[first][next[first]]))
        first = a;
    order.push_back({first, next[first]++});
  }
  return order;
}

}  // namespace tsmpc::view
