// Monte-Carlo measurement of TPT with the campaign engine's sub-segments and
// streams (docs/tpt.md "Measured"): the initial-pose part (paper Figure 6)
// and the trajectory part (Figure 7) of TPT's targets.
//
// By default it runs on the test fixture (a 3 m drive), where only the
// initial-pose targets are meaningful. With ALPER_TPT_DATASET=DIR (e.g.
// datasets/tpt_traverse, tests/localizers/tpt/scenes/tpt_traverse.json) it
// runs ALPER_TPT_RUNS (default 60) runs on 15-40 m sub-segments and checks the
// trajectory targets too; ALPER_TPT_CSV=FILE writes one row per run,
// ALPER_TPT_TRACE=RUN prints the trajectory run RUN frame by frame,
// ALPER_TPT_TRACE_FIRST=1 each first estimate's tie-points (part 1),
// ALPER_TPT_OPTIONS='{...}' sets TPT options, ALPER_TPT_SEED the seed (7).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include <gtest/gtest.h>

#include "alper/campaign/noise.h"
#include "alper/localizers/tpt/tpt.h"
#include "alper/tests/localizers/tpt/tpt_test_data.h"

namespace alper::tpt {
namespace {

const char* Env(const char* name) { return std::getenv(name); }

const Dataset& Data() {
  static const Dataset d = Dataset::Open(Env("ALPER_TPT_DATASET") ? Env("ALPER_TPT_DATASET")
                                                                   : testing::SmallDatasetDir());
  return d;
}

Pose2 Truth(int f) { return Data().poses()[f].world_from_rover.ToPose2(); }
double XyError(const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

struct RunResult {
  int first = 0, last = 0;
  double distance_m = 0;
  bool first_estimated = false, first_degraded = false;
  std::string first_reason;
  int tie_points = 0;                 // the operator's, in the first image
  double first_error_m = NAN, first_yaw_deg = NAN;
  double final_error_m = NAN, final_dr_error_m = NAN;
  int estimates = 0, frames = 0;
  TptRunStats stats;
};

RunResult RunOne(const TptFactory& factory, uint64_t seed, uint64_t run, double min_m,
                 double max_m, double feature_px, double offset_m, double heading_deg,
                 bool trace = false) {
  Rng roll_rng = Rng::ForStream(seed, 2 * run);
  Rng method_rng = Rng::ForStream(seed, 2 * run + 1);
  RunResult res;
  std::tie(res.first, res.last) = campaign::PickSubSegment(Data().poses(), min_m, max_m, roll_rng);
  // The drift: a scale error and a heading drift sharing a total error
  // drawn in [2, 9] % of the distance (the campaign's systematic drift,
  // whose signs it draws).
  const double pct = roll_rng.Uniform(2.0, 9.0) / 100.0;
  const double share = roll_rng.Uniform(0.2, 0.8);
  double length = 0;
  for (int f = res.first + 1; f <= res.last; ++f) length += XyError(Truth(f), Truth(f - 1));
  length = std::max(length, 1.0);
  campaign::NoiseConfig noise;
  noise.initial_offset_m = offset_m;
  noise.initial_heading_deg = heading_deg;
  noise.scale_error_pct = 100 * pct * share;
  // A heading drift h deg/m gives a lateral error of about h·d²/2 (rad): h
  // chosen for (1 - share) of the pct at the segment's length.
  noise.heading_drift_deg_per_m = RadToDeg(2 * pct * (1 - share) / length);
  const std::vector<loc::LocalizerInput> inputs =
      campaign::MakeNoisyTrajectory(Data().poses(), res.first, res.last, noise, roll_rng).inputs;
  auto loc = factory.NewTptRun(res.first, method_rng, {feature_px, 0.0});
  bool have_fix = false;
  Pose2 fix, input_at_fix;
  for (size_t i = 0; i < inputs.size(); ++i) {
    const loc::LocalizerEstimate e = loc->Process(inputs[i]);
    const Pose2 truth = Truth(inputs[i].frame);
    if (i == 0) {
      res.tie_points = loc->tie_points().NumTiePoints();
      res.first_estimated = e.estimated;
      res.first_degraded = e.degraded;
      res.first_reason = e.reason;
      if (e.estimated) {
        res.first_error_m = XyError(e.world_from_rover, truth);
        res.first_yaw_deg = std::abs(RadToDeg(WrapAngle(e.world_from_rover.yaw - truth.yaw)));
      }
    }
    if (i == 0 && Env("ALPER_TPT_TRACE_FIRST") && offset_m > 0) {
      // Part 1: each tie-point's landmark against its rock (m), its range.
      std::printf("first frame %d: %s error %.3f m %.2f deg, n=%d rms %.3f:", inputs[i].frame,
                  e.estimated ? "estimate" : "none", res.first_error_m, res.first_yaw_deg,
                  e.inliers, e.score);
      for (const FeatureView& f : loc->features()) {
        const Eigen::Vector2d p_l =
            inputs[i].world_from_rover.Inverse() * Eigen::Vector2d(f.point_in_odometry.head<2>());
        const Eigen::Vector2d p_w = truth * p_l;
        for (const Rock& r : Data().rocks())
          if (r.id == f.landmark_id)
          {
            // Offset along the ray from the rover (+: farther) and across it.
            const Eigen::Vector2d off = p_w - Eigen::Vector2d(r.x, r.y);
            const Eigen::Vector2d ray = (p_w - Eigen::Vector2d(truth.x, truth.y)).normalized();
            std::printf(" [%lld d%.2f r%.1f off %.2f along %+.2f across %+.2f]", r.id,
                        r.diameter_m, p_l.norm(), off.norm(), off.dot(ray),
                        ray.x() * off.y() - ray.y() * off.x());
          }
      }
      std::printf("\n");
    }
    if (trace) {
      // Where each current landmark really is against its rock.
      std::string offsets;
      for (const FeatureView& f : loc->features()) {
        if (f.lost || f.last_frame != inputs[i].frame) continue;
        const Eigen::Vector2d p_l =
            inputs[i].world_from_rover.Inverse() * Eigen::Vector2d(f.point_in_odometry.head<2>());
        const Eigen::Vector2d p_w = truth * p_l;
        for (const Rock& r : Data().rocks())
          if (r.id == f.landmark_id) {
            char b[48];
            std::snprintf(b, sizeof b, " %s%lld:%.2f", f.from_operator ? "T" : "c", r.id,
                          (p_w - Eigen::Vector2d(r.x, r.y)).norm());
            offsets += b;
          }
      }
      std::printf("  frame %d: offsets%s\n", inputs[i].frame, offsets.c_str());
    }
    if (trace)
      std::printf("  frame %d: %s%s n=%d error %.3f m (input %.3f m), features %zu, %s\n",
                  inputs[i].frame, e.estimated ? "estimate" : "none",
                  e.degraded ? " (degraded)" : "", e.inliers,
                  e.estimated ? XyError(e.world_from_rover, truth) : NAN,
                  XyError(inputs[i].world_from_rover, truth), loc->features().size(),
                  e.reason.empty() ? loc->stats().last_loss.c_str() : e.reason.c_str());
    if (e.estimated && !e.degraded) {
      ++res.estimates;
      have_fix = true;
      fix = e.world_from_rover;
      input_at_fix = inputs[i].world_from_rover;
    }
  }
  res.frames = static_cast<int>(inputs.size());
  res.distance_m = inputs.back().distance_m;
  // What the rover believes at the end: the last fix moved by odometry since.
  const Pose2 end_input = inputs.back().world_from_rover;
  const Pose2 nav = have_fix ? fix * (input_at_fix.Inverse() * end_input) : end_input;
  res.final_error_m = XyError(nav, Truth(res.last));
  res.final_dr_error_m = XyError(end_input, Truth(res.last));
  res.stats = loc->stats();
  return res;
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}

TEST(TptCampaign, InitialPoseAndTrajectoryTargets) {
  const bool long_dataset = Env("ALPER_TPT_DATASET") != nullptr;
  const int runs = Env("ALPER_TPT_RUNS") ? std::atoi(Env("ALPER_TPT_RUNS")) : (long_dataset ? 60 : 12);
  const double feature_px = Env("ALPER_TPT_FEATURE_PX") ? std::atof(Env("ALPER_TPT_FEATURE_PX")) : 10;
  // ALPER_TPT_OPTIONS='{"creation": {...}}' overrides options (JSON text).
  const TptOptions options = Env("ALPER_TPT_OPTIONS")
                                 ? TptOptionsFromJson(nlohmann::json::parse(Env("ALPER_TPT_OPTIONS")),
                                                      "ALPER_TPT_OPTIONS")
                                 : TptOptions();
  const TptFactory factory(Data(), options);
  // ALPER_TPT_SEED: master seed of part 1 (part 2 uses the next one).
  const uint64_t seed = Env("ALPER_TPT_SEED") ? std::strtoull(Env("ALPER_TPT_SEED"), nullptr, 10) : 7;
  // The fixture: its whole 3 m drive; a long dataset: 15-40 m sub-segments.
  const double min_m = long_dataset ? 15 : 1e3, max_m = long_dataset ? 40 : 1e3;

  // Part 1 (Figure 6): first estimates, 5 m / 5 deg initial error; by the
  // number of tie-points the operator found (>= 3, 2).
  std::vector<double> first_xy, first_yaw, two_xy, two_yaw;
  int too_few = 0, flagged_two = 0, rejected = 0, refused = 0, uncertain = 0;
  // Part 2 (Figure 7): no initial error, 2-9 % odometry drift.
  std::vector<double> final_tpt, final_dr, final_pct, dr_pct;
  int better = 0;
  std::FILE* csv = Env("ALPER_TPT_CSV") ? std::fopen(Env("ALPER_TPT_CSV"), "w") : nullptr;
  if (csv)
    std::fprintf(csv, "run,part,first,last,distance_m,tie_points,first_error_m,first_yaw_deg,"
                      "final_error_m,final_dr_error_m,estimates,frames,tracked,lost,created\n");
  for (int run = 0; run < runs; ++run) {
    const RunResult a = RunOne(factory, seed, run, min_m, max_m, feature_px, 5.0, 5.0);
    if (a.tie_points >= 2 && !a.first_estimated &&
        (a.first_reason.rfind("inconsistent fit", 0) == 0 ||
         a.first_reason.rfind("inconsistent with the input pose", 0) == 0)) {
      ++refused;  // pose.consistency_probability, pose.prior_probability
    } else if (a.tie_points >= 3 && !a.first_estimated &&
               a.first_reason.rfind("heading too uncertain", 0) == 0) {
      ++uncertain;  // pose.max_heading_sigma_deg
    } else if (a.tie_points >= 3) {
      // Degraded only when a tie-point broke the constellation (2 left).
      EXPECT_TRUE(a.first_estimated) << "run " << run << ": " << a.first_reason;
      rejected += a.first_degraded;
      first_xy.push_back(a.first_error_m);
      first_yaw.push_back(a.first_yaw_deg);
    } else if (a.tie_points == 2) {
      EXPECT_TRUE(a.first_estimated && a.first_degraded) << "run " << run;
      flagged_two += a.first_degraded;
      two_xy.push_back(a.first_error_m);
      two_yaw.push_back(a.first_yaw_deg);
    } else {
      ++too_few;
    }
    const bool trace = Env("ALPER_TPT_TRACE") && std::atoi(Env("ALPER_TPT_TRACE")) == run;
    const RunResult b = RunOne(factory, seed + 1, run, min_m, max_m, feature_px, 0.0, 0.0, trace);
    final_tpt.push_back(b.final_error_m);
    final_dr.push_back(b.final_dr_error_m);
    final_pct.push_back(100 * b.final_error_m / std::max(b.distance_m, 1e-9));
    dr_pct.push_back(100 * b.final_dr_error_m / std::max(b.distance_m, 1e-9));
    better += b.final_error_m < b.final_dr_error_m;
    for (const auto* r : {&a, &b})
      if (csv)
        std::fprintf(csv, "%d,%d,%d,%d,%.3f,%d,%.4f,%.3f,%.4f,%.4f,%d,%d,%d,%d,%d\n", run,
                     r == &a ? 1 : 2, r->first, r->last, r->distance_m, r->tie_points,
                     r->first_error_m, r->first_yaw_deg, r->final_error_m, r->final_dr_error_m,
                     r->estimates, r->frames, r->stats.tracked, r->stats.lost, r->stats.created);
  }
  if (csv) std::fclose(csv);
  std::printf("%s, %d runs, %.0f px clicks\n", Data().name().c_str(), runs, feature_px);
  std::printf("  initial pose, >= 3 tie-points: %zu runs, mean error %.3f m, %.2f deg (%d degraded "
              "by a rejected tie-point)\n",
              first_xy.size(), Mean(first_xy), Mean(first_yaw), rejected);
  std::printf("  initial pose, 2 tie-points (degraded): %zu runs, mean error %.3f m, %.2f deg\n",
              two_xy.size(), Mean(two_xy), Mean(two_yaw));
  std::printf("  initial pose, < 2 tie-points in view: %d runs (no estimate)\n", too_few);
  std::printf("  initial pose, refused as an inconsistent fit or by the input pose: %d runs\n", refused);
  std::printf("  initial pose, refused for its heading sigma: %d runs\n", uncertain);
  std::printf("  trajectory: final error %.3f m = %.2f %% of the distance (dead reckoning %.3f m "
              "= %.2f %%), TPT better in %d/%d runs\n",
              Mean(final_tpt), Mean(final_pct), Mean(final_dr), Mean(dr_pct), better, runs);
  ASSERT_GE(first_xy.size(), runs / 2u) << "the scenes are made for >= 3 tie-points in view";
  EXPECT_EQ(flagged_two, static_cast<int>(two_xy.size()));
  EXPECT_LE(Mean(first_xy), 0.3);
  EXPECT_LE(Mean(first_yaw), 1.0);
  if (long_dataset) {
    EXPECT_GE(better, 0.9 * runs);
    EXPECT_LT(Mean(final_pct), 3.2);
  }
}

}  // namespace
}  // namespace alper::tpt
