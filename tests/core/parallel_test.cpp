#include "core/parallel.h"

#include <cmath>

#include <atomic>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "core/progress.h"

namespace alper {
namespace {

TEST(ParallelFor, EveryItemOnceWhateverTheThreads) {
  for (int threads : {0, 1, 3, 8}) {
    std::vector<int> hits(1000, 0);
    ParallelFor(hits.size(), threads, [&](size_t i) { hits[i] += static_cast<int>(i) + 1; });
    for (size_t i = 0; i < hits.size(); ++i) ASSERT_EQ(hits[i], static_cast<int>(i) + 1) << threads << " threads";
  }
  int calls = 0;
  ParallelFor(0, 4, [&](size_t) { ++calls; });
  EXPECT_EQ(calls, 0);
}

// The first failure reaches the caller and stops handing out items.
TEST(ParallelFor, RethrowsTheFirstFailure) {
  std::atomic<int> done{0};
  EXPECT_THROW(ParallelFor(100000, 2,
                           [&](size_t i) {
                             if (i == 10) throw std::runtime_error("item 10");
                             ++done;
                           }),
               std::runtime_error);
  EXPECT_LT(done.load(), 100000 - 1);
  EXPECT_GE(DefaultThreads(0), 1);
  EXPECT_EQ(DefaultThreads(3), 3);
}

// The progress line's durations: per-item times of fast runs in ms.
TEST(Progress, DurationsReadAtEveryScale) {
  EXPECT_EQ(Progress::FormatDuration(0.0021), "2.10ms");
  EXPECT_EQ(Progress::FormatDuration(0.044), "44ms");
  EXPECT_EQ(Progress::FormatDuration(12.34), "12.3s");
  EXPECT_EQ(Progress::FormatDuration(125), "2m05s");
  EXPECT_EQ(Progress::FormatDuration(7300), "2h01m");
  EXPECT_EQ(Progress::FormatDuration(0), "0s");
  EXPECT_EQ(Progress::FormatDuration(NAN), "?");
}

}  // namespace
}  // namespace alper
