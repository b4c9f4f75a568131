#include "alper/core/rng.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace alper {
namespace {

TEST(Rng, SameSeedSameSequenceOtherSeedOther) {
  Rng a(42), b(42), c(43);
  int same = 0;
  for (int i = 0; i < 1000; ++i) {
    const uint64_t va = a.NextU64();
    EXPECT_EQ(va, b.NextU64());
    same += va == c.NextU64();
  }
  EXPECT_EQ(same, 0);
}

TEST(Rng, StreamsDependOnlyOnSeedAndId) {
  // Draw stream 5 after others and directly: the same numbers.
  Rng s0 = Rng::ForStream(9, 0);
  for (int i = 0; i < 10; ++i) s0.Normal();
  Rng direct = Rng::ForStream(9, 5);
  Rng again = Rng::ForStream(9, 5);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(direct.Normal(), again.Normal());
  // Neighbouring streams are uncorrelated.
  Rng x = Rng::ForStream(9, 1), y = Rng::ForStream(9, 2);
  double sxy = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) sxy += x.Normal() * y.Normal();
  EXPECT_LT(std::abs(sxy / n), 4.0 / std::sqrt(n));  // 4 sigma of the estimator
}

TEST(Rng, NormalHasUnitMomentsUniformIsFlat) {
  Rng rng(1);
  const int n = 200000;
  double s = 0, s2 = 0, u = 0;
  std::vector<int> bins(10, 0);
  for (int i = 0; i < n; ++i) {
    const double v = rng.Normal();
    s += v;
    s2 += v * v;
    const double w = rng.Uniform();
    u += w;
    bins[static_cast<int>(w * 10)]++;
  }
  EXPECT_NEAR(s / n, 0.0, 4.0 / std::sqrt(n));
  EXPECT_NEAR(s2 / n, 1.0, 4.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(u / n, 0.5, 4.0 * std::sqrt(1.0 / 12 / n));
  for (int b : bins) EXPECT_NEAR(b, n / 10, 4.0 * std::sqrt(n * 0.1 * 0.9));
  for (int i = 0; i < 1000; ++i) EXPECT_LT(rng.UniformInt(7), 7u);
}

}  // namespace
}  // namespace alper
