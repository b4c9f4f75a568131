// A campaign's operator noise reaches the TPT runs: the noise configuration's
// feature_noise_px / orbital_noise_px are the simulated operator's clicks
// (LocalizerFactory::NewRun with loc::GroundNoise), on the rendered fixture,
// through the real campaign engine.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "alper/localizers/registry.h"
#include "alper/campaign/runner.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/tests/core/test_dataset.h"
#include "alper/tests/localizers/tpt/tpt_test_data.h"

namespace alper::tpt {
namespace {

// Two feature-noise levels, first estimates only (a one-frame sub-segment),
// from a 5 m / 5 deg initial error.
campaign::CampaignConfig TwoLevels(int runs) {
  const nlohmann::json j = {
      {"datasets", {testing::SmallDatasetDir()}},
      // Without the heading gate (pose.max_heading_sigma_deg), which refuses
      // most fits of 30 px clicks: this is about the noise reaching the runs.
      {"methods", {{{"method", "tpt"}, {"options", {{"pose", {{"max_heading_sigma_deg", 0}}}}}}}},
      {"noise",
       {{{"initial_offset_m", 5}, {"initial_heading_deg", 5}, {"feature_noise_px", 2}},
        {{"initial_offset_m", 5}, {"initial_heading_deg", 5}, {"feature_noise_px", 30},
         {"orbital_noise_px", 2}}}},
      {"runs_per_config", runs},
      {"segment_length_m", {0, 0}},
      {"seed", 5}};
  return campaign::CampaignConfig::FromJson(j, "test");
}

std::string RowsWithoutRuntime(const std::string& dir) {
  std::string s;
  for (auto r : campaign::ReadRuns(dir + "/runs.csv")) {
    r.runtime_ms = 0;
    for (const auto& c : r.ToCells()) s += c + ",";
    s += "\n";
  }
  return s;
}

TEST(TptCampaignNoise, LargerFeatureNoiseGivesLargerInitialErrorsDeterministically) {
  const int runs = 16;
  const auto config = TwoLevels(runs);
  const std::string out = alper::testing::FreshDir("tpt_campaign_noise");
  campaign::CampaignOptions one;
  one.out_dir = out + "/t1";
  one.threads = 1;
  one.progress = false;
  ASSERT_EQ(campaign::RunCampaign(config, one).runs_done, 2u * runs);
  campaign::CampaignOptions two = one;
  two.out_dir = out + "/t2";
  two.threads = 2;
  campaign::RunCampaign(config, two);
  // The same rows whatever the thread count (runtime is wall time).
  EXPECT_EQ(RowsWithoutRuntime(one.out_dir), RowsWithoutRuntime(two.out_dir));

  std::map<int, double> sum, yaw_sum;
  std::map<int, int> n;
  for (const auto& r : campaign::ReadRuns(one.out_dir + "/runs.csv")) {
    EXPECT_EQ(r.first_frame, r.last_frame) << "a one-frame sub-segment";
    EXPECT_DOUBLE_EQ(r.noise.feature_noise_px, r.noise_id == 0 ? 2.0 : 30.0);
    if (!r.estimated || r.inliers < 3) continue;
    sum[r.noise_id] += r.error_xy_m;
    yaw_sum[r.noise_id] += std::abs(r.error_yaw_deg);
    ++n[r.noise_id];
  }
  // The fixture has >= 3 tie-point rocks in view from every frame.
  ASSERT_GE(n[0], runs * 3 / 4);
  ASSERT_GE(n[1], runs / 2);
  const double mean_2px = sum[0] / n[0], mean_30px = sum[1] / n[1];
  std::printf("mean first-estimate error: 2 px %.3f m %.2f deg (%d), 30 px %.3f m %.2f deg (%d)\n",
              mean_2px, yaw_sum[0] / n[0], n[0], mean_30px, yaw_sum[1] / n[1], n[1]);
  // Were the noise configuration ignored, both levels would click with the
  // options' 10 px and give errors of one population: 30 px clicks (and
  // 0.5 m orbital clicks) must cost clearly more than 2 px ones.
  EXPECT_GT(mean_30px, 2 * mean_2px);
  // Two feature-noise levels: the report draws Figure 6.
  std::string log;
  ASSERT_EQ(alper::testing::RunAlper("report " + one.out_dir, &log), 0) << log;
  EXPECT_GT(std::filesystem::file_size(one.out_dir + "/tpt_feature_noise.png"), 5000u);
}

TEST(TptCampaignNoise, OperatorNoiseInTheMethodOptionsIsRefused) {
  // It would be overridden by the noise configuration's: refused, naming it.
  try {
    loc::MakeFactory("tpt", testing::SmallDataset(),
                          {{"operator", {{"feature_noise_px", 15}}}});
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("operator.feature_noise_px"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(loc::MakeFactory("tpt", testing::SmallDataset(),
                                        {{"operator", {{"num_tie_points", 4}}}}));
}

// A systematic odometry drift reaches the runs (dead reckoning ends the
// configured share of the distance off), TPT ends below it, and the report
// draws and tabulates the end of the trajectory against dead reckoning.
TEST(TptCampaignNoise, ADriftCampaignReportsTheTrajectoryEnd) {
  const nlohmann::json j = {
      {"datasets", {testing::SmallDatasetDir()}},
      {"methods", {"dr", {{"method", "tpt"}, {"options", {{"pose", {{"propagate", true}}}}}}}},
      {"noise", {{{"scale_error_pct", 9}, {"heading_drift_deg_per_m", 0.5}, {"feature_noise_px", 10}}}},
      {"runs_per_config", 10},
      {"segment_length_m", {100, 100}},  // the whole 3 m drive
      {"seed", 3}};
  const auto config = campaign::CampaignConfig::FromJson(j, "test");
  campaign::CampaignOptions opt;
  opt.out_dir = alper::testing::FreshDir("tpt_campaign_drift");
  opt.progress = false;
  campaign::RunCampaign(config, opt);
  int tpt_runs = 0, below = 0;
  for (const auto& r : campaign::ReadRuns(opt.out_dir + "/runs.csv")) {
    // 9 % along the path, 0.5 deg/m x d^2 / 2 across it: 9.1 % at 3 m.
    const double dr_pct = 100 * r.final_dr_error_xy_m / r.segment_length_m;
    EXPECT_GT(dr_pct, 8.9) << "run " << r.run_id;
    EXPECT_LT(dr_pct, 9.5) << "run " << r.run_id;
    if (r.method != "tpt") continue;
    ++tpt_runs;
    below += r.final_error_xy_m < r.final_dr_error_xy_m;
  }
  ASSERT_EQ(tpt_runs, 10);
  EXPECT_GE(below, 7);
  std::string log;
  ASSERT_EQ(alper::testing::RunAlper("report " + opt.out_dir, &log), 0) << log;
  const std::string md = ReadTextFile(opt.out_dir + "/summary.md");
  EXPECT_NE(md.find("| all 10 | " + std::to_string(below) + " | "), std::string::npos) << md;
  EXPECT_NE(md.find("scale 9 %, drift 0.5°/m"), std::string::npos) << md;
  EXPECT_GT(std::filesystem::file_size(opt.out_dir + "/tpt_trajectory_end.png"), 5000u);
}

}  // namespace
}  // namespace alper::tpt
