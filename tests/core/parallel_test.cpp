#include "alper/core/parallel.h"

#include <cmath>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "alper/core/progress.h"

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

// The first failure reaches the caller, and no thread draws a new item once
// its own item failed. Every item from 10 on throws, so whatever the
// scheduling each thread runs at most one of them: the count below holds
// exactly, with no race between a failure and the other threads' items.
TEST(ParallelFor, RethrowsTheFirstFailure) {
  for (int threads : {1, 2, 4}) {
    std::vector<std::atomic<int>> runs(1000);
    std::atomic<int> failed_items{0};
    try {
      ParallelFor(runs.size(), threads, [&](size_t i) {
        ++runs[i];
        if (i >= 10) {
          ++failed_items;
          throw std::runtime_error("item " + std::to_string(i));
        }
      });
      ADD_FAILURE() << "no exception with " << threads << " threads";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("item ", 0), 0u) << e.what();
    }
    // Items are handed out in increasing order and each drawn item runs.
    for (size_t i = 0; i < 10; ++i) EXPECT_EQ(runs[i].load(), 1) << "item " << i << ", " << threads << " threads";
    for (const auto& r : runs) EXPECT_LE(r.load(), 1);
    EXPECT_GE(failed_items.load(), 1);
    EXPECT_LE(failed_items.load(), threads) << threads << " threads";
  }
  // One thread: nothing runs after the failing item.
  int after = 0;
  EXPECT_THROW(ParallelFor(100, 1,
                           [&](size_t i) {
                             if (i == 10) throw std::runtime_error("item 10");
                             if (i > 10) ++after;
                           }),
               std::runtime_error);
  EXPECT_EQ(after, 0);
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
