#include "alper/campaign/regress.h"

#include <gtest/gtest.h>

namespace alper::campaign {
namespace {

nlohmann::json Summary(double success, double error, double runtime) {
  return {{"methods",
           {{"cm", {{"success_rate", success}, {"estimation_rate", 0.95}, {"mean_error_m", error},
                    {"wrong_rate_runs", 0.0}, {"median_runtime_ms", runtime}}}}}};
}

std::string StatusOf(const std::vector<RegressRow>& rows, const std::string& metric) {
  for (const auto& r : rows)
    if (r.metric == metric) return r.status;
  return "absent";
}

TEST(Regress, AWorseLocaliserFailsABetterOnePasses) {
  const auto base = Summary(0.99, 0.30, 10);
  // 3 points of success lost: beyond the 2-point tolerance.
  auto rows = CompareWithBaseline(Summary(0.96, 0.30, 10), base, nlohmann::json::object());
  EXPECT_EQ(StatusOf(rows, "success_rate"), "WORSE");
  EXPECT_TRUE(AnyWorse(rows));
  // One point lost is within tolerance; a smaller error is better.
  rows = CompareWithBaseline(Summary(0.98, 0.20, 10), base, nlohmann::json::object());
  EXPECT_EQ(StatusOf(rows, "success_rate"), "ok");
  EXPECT_EQ(StatusOf(rows, "mean_error_m"), "better");
  EXPECT_FALSE(AnyWorse(rows));
  // Timings are ratios: 2.5x slower fails, 1.5x passes.
  EXPECT_EQ(StatusOf(CompareWithBaseline(Summary(0.99, 0.3, 25), base, {}), "median_runtime_ms"), "WORSE");
  EXPECT_EQ(StatusOf(CompareWithBaseline(Summary(0.99, 0.3, 15), base, {}), "median_runtime_ms"), "ok");
  // Stated tolerances override the defaults.
  rows = CompareWithBaseline(Summary(0.96, 0.30, 10), base, {{"success_rate", 0.05}});
  EXPECT_EQ(StatusOf(rows, "success_rate"), "ok");
}

TEST(Regress, AMethodThatStopsEstimatingIsWorse) {
  const auto base = Summary(0.99, 0.30, 10);
  nlohmann::json now = Summary(0.0, 0.3, 10);
  now["methods"]["cm"]["mean_error_m"] = nullptr;  // no estimate at all
  EXPECT_EQ(StatusOf(CompareWithBaseline(now, base, {}), "mean_error_m"), "WORSE");
  const nlohmann::json none = {{"methods", nlohmann::json::object()}};
  EXPECT_TRUE(AnyWorse(CompareWithBaseline(none, base, {})));
  EXPECT_NE(FormatRegressTable(CompareWithBaseline(none, base, {})).find("WORSE"), std::string::npos);
}

TEST(Regress, TimingsAreComparedAtTheMachinesCalibratedSpeed) {
  const auto base = Summary(0.99, 0.30, 10);
  // 2.5x slower on a machine 2.5x slower than the baseline's: the code did
  // not get slower. The same on an equally fast machine is WORSE, and a
  // faster machine shows a slower code sooner.
  EXPECT_EQ(StatusOf(CompareWithBaseline(Summary(0.99, 0.3, 25), base, {}, 2.5), "median_runtime_ms"), "ok");
  EXPECT_EQ(StatusOf(CompareWithBaseline(Summary(0.99, 0.3, 25), base, {}, 1.0), "median_runtime_ms"), "WORSE");
  EXPECT_EQ(StatusOf(CompareWithBaseline(Summary(0.99, 0.3, 15), base, {}, 0.5), "median_runtime_ms"), "WORSE");
  EXPECT_THROW(CompareWithBaseline(base, base, {}, 0.0), std::exception);
  // The calibration measures a real workload (about 30 ms unloaded).
  const double one = CalibrationMs(1);
  EXPECT_GT(one, 0.5);
  EXPECT_LT(one, 5000.0);
}

}  // namespace
}  // namespace alper::campaign
