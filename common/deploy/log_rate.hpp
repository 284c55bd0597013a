#pragma once
// How often every service logs a repeated condition (a refused sample, a failed write): the
// first 20 times, then every 1000th. Events are not limited.
#include <cstdint>

namespace tsmpc::deploy {

inline bool worth_logging(uint64_t n) { return n <= 20 || n % 1000 == 0; }

}  // namespace tsmpc::deploy
