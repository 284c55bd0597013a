#include <gtest/gtest.h>

#include "fakes.hpp"

namespace loop = tsmpc::loop;

TEST(Reporter, RepeatedConditionsAreLoggedTwentyTimesThenEveryThousandth) {
  int logged = 0;
  for (uint64_t n = 1; n <= 5000; ++n) logged += loop::worth_logging(n);
  EXPECT_EQ(logged, 20 + 5);  // 1..20, then 1000, 2000, ..., 5000
  EXPECT_FALSE(loop::worth_logging(21));
  EXPECT_TRUE(loop::worth_logging(3000));
}
