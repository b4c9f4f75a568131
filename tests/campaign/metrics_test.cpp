#include "alper/campaign/metrics.h"

#include <gtest/gtest.h>

#include "alper/campaign/runner.h"

namespace alper::campaign {
namespace {

RunRecord MakeRun(bool estimated, double error_m, double runtime_ms) {
  RunRecord r;
  r.estimated = estimated;
  r.error_xy_m = error_m;
  r.runtime_ms = runtime_ms;
  return r;
}

TEST(Metrics, RatesRepartitionAndThroughput) {
  const std::vector<RunRecord> runs = {MakeRun(true, 0.5, 10), MakeRun(true, 2.0, 20), MakeRun(true, 12.0, 30),
                                       MakeRun(false, NAN, 60)};
  std::vector<const RunRecord*> p;
  for (const auto& r : runs) p.push_back(&r);
  const GroupMetrics m = ComputeMetrics(p, 1.25);
  EXPECT_EQ(m.estimates, 3u);
  EXPECT_DOUBLE_EQ(m.estimation_rate, 0.75);
  EXPECT_DOUBLE_EQ(m.success_rate, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(m.success_rate_runs, 0.25);
  EXPECT_DOUBLE_EQ(m.share_above_10, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(m.wrong_rate_runs, 0.25);
  EXPECT_NEAR(m.mean_error_m, 14.5 / 3.0, 1e-12);
  // Every run's time counts, estimated or not: 120 ms over 4 runs.
  EXPECT_DOUBLE_EQ(m.mean_runtime_ms, 30.0);
  EXPECT_DOUBLE_EQ(m.runs_per_core_second, 1000.0 / 30.0);
  EXPECT_DOUBLE_EQ(m.ToJson().at("runs_per_core_second").get<double>(), 1000.0 / 30.0);
}

}  // namespace
}  // namespace alper::campaign
