#include "alper/core/stats.h"

#include <cmath>

#include <gtest/gtest.h>

namespace alper {
namespace {

TEST(Quantile, NearestRank) {
  EXPECT_TRUE(std::isnan(Quantile({}, 0.5)));
  EXPECT_EQ(Quantile({3, 1, 2}, 0.5), 2);
  EXPECT_EQ(Quantile({4, 1, 3, 2}, 0.5), 3);  // upper middle of an even count
  EXPECT_EQ(Quantile({5, 1, 4, 2, 3}, 0.0), 1);
  EXPECT_EQ(Quantile({5, 1, 4, 2, 3}, 1.0), 5);
  EXPECT_EQ(Quantile({5, 1, 4, 2, 3}, 0.95), 5);  // round(3.8) = 4
}

}  // namespace
}  // namespace alper
