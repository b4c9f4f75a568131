#include "alper/campaign/noise.h"

#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "alper/core/error.h"

namespace alper::campaign {
namespace {

// A 30 m arc sampled every 0.3 m.
std::vector<FramePose> Arc() {
  std::vector<FramePose> poses;
  for (int i = 0; i <= 100; ++i) {
    const double a = i * 0.3 / 50.0;  // radius 50 m
    FramePose p;
    p.frame = i;
    p.t = i;
    p.world_from_rover = Pose3(QuaternionFromRpy(0, 0, a + M_PI / 2),
                               Eigen::Vector3d(50 * std::cos(a), 50 * std::sin(a), 0));
    poses.push_back(p);
  }
  return poses;
}

TEST(Noise, WithoutNoiseTheInputIsTheTruth) {
  Rng rng(1);
  const auto t = MakeNoisyTrajectory(Arc(), 10, 60, NoiseConfig{}, rng);
  ASSERT_EQ(t.inputs.size(), 51u);
  for (size_t i = 0; i < t.inputs.size(); ++i) {
    EXPECT_NEAR(t.inputs[i].world_from_rover.x, t.truth[i].x, 1e-9);
    EXPECT_NEAR(t.inputs[i].world_from_rover.y, t.truth[i].y, 1e-9);
    EXPECT_NEAR(WrapAngle(t.inputs[i].world_from_rover.yaw - t.truth[i].yaw), 0, 1e-12);
  }
  EXPECT_NEAR(t.inputs.back().distance_m, 50 * 0.3, 1e-3);  // chord ≈ arc at this radius
}

TEST(Noise, InitialErrorHasTheConfiguredMagnitudeAndRandomDirection) {
  NoiseConfig n;
  n.initial_offset_m = 10;
  n.initial_heading_deg = 5;
  double sx = 0, sy = 0;
  for (int run = 0; run < 400; ++run) {
    Rng rng = Rng::ForStream(3, run);
    const auto t = MakeNoisyTrajectory(Arc(), 0, 0, n, rng);
    const double dx = t.inputs[0].world_from_rover.x - t.truth[0].x;
    const double dy = t.inputs[0].world_from_rover.y - t.truth[0].y;
    EXPECT_NEAR(std::hypot(dx, dy), 10.0, 1e-9);
    EXPECT_NEAR(std::abs(RadToDeg(WrapAngle(t.inputs[0].world_from_rover.yaw - t.truth[0].yaw))), 5.0, 1e-9);
    sx += dx;
    sy += dy;
  }
  // Mean of 400 uniform directions of length 10: σ per axis 10/sqrt(2*400).
  EXPECT_LT(std::hypot(sx, sy) / 400, 4 * 10 / std::sqrt(800.0));
}

TEST(Noise, StepErrorsAccumulateLikeARandomWalk) {
  NoiseConfig n;
  n.step_error_m = 0.1;
  const int steps = 50;
  double sum_sq = 0;
  const int runs = 400;
  for (int run = 0; run < runs; ++run) {
    Rng rng = Rng::ForStream(5, run);
    const auto t = MakeNoisyTrajectory(Arc(), 0, steps, n, rng);
    const double e = std::hypot(t.inputs.back().world_from_rover.x - t.truth.back().x,
                                t.inputs.back().world_from_rover.y - t.truth.back().y);
    sum_sq += e * e;
  }
  // Without heading noise the end error is a sum of `steps` independent
  // steps of RMS 0.1 m: E[e^2] = steps * 0.01. 400 runs give ±10 % (2σ of a chi-square mean).
  EXPECT_NEAR(sum_sq / runs, steps * 0.01, 0.15 * steps * 0.01);
}

// The systematic drift: a scale error stretches the path from its start by
// the same factor, a heading drift turns the input by the same angle per
// metre; each has a sign per run, both signs come up, and the input's
// covariance covers the drift at 1 sigma.
TEST(Noise, SystematicDriftScalesAndTurnsTheSteps) {
  NoiseConfig n;
  n.scale_error_pct = 5;
  n.heading_drift_deg_per_m = 0.2;
  const auto arc = Arc();
  int longer = 0, left = 0;
  const int runs = 200;
  for (int run = 0; run < runs; ++run) {
    Rng rng = Rng::ForStream(11, run);
    const auto s = MakeNoisyTrajectory(arc, 0, 100, n, rng);
    const double d = s.inputs.back().distance_m;
    const double yaw_error = WrapAngle(s.inputs.back().world_from_rover.yaw - s.truth.back().yaw);
    ASSERT_NEAR(std::abs(yaw_error), DegToRad(0.2) * d, 1e-9);
    left += yaw_error > 0;
    // The length driven in the input, against the truth's.
    double input_length = 0;
    for (size_t i = 1; i < s.inputs.size(); ++i)
      input_length += std::hypot(s.inputs[i].world_from_rover.x - s.inputs[i - 1].world_from_rover.x,
                                 s.inputs[i].world_from_rover.y - s.inputs[i - 1].world_from_rover.y);
    ASSERT_NEAR(std::abs(input_length / d - 1), 0.05, 1e-6);
    longer += input_length > d;
    const double sys_xy = 0.05 * d + 0.5 * DegToRad(0.2) * d * d;
    EXPECT_NEAR(s.inputs.back().covariance(0, 0), std::pow(0.05, 2) + sys_xy * sys_xy, 1e-12);
    EXPECT_NEAR(s.inputs.back().covariance(2, 2),
                std::pow(DegToRad(0.5), 2) + std::pow(DegToRad(0.2) * d, 2), 1e-12);
  }
  // Binomial(200, 1/2): 100 ± 30 at 4 sigma.
  EXPECT_NEAR(longer, runs / 2, 30);
  EXPECT_NEAR(left, runs / 2, 30);
}

TEST(Noise, DriftKeysAreReadAndChecked) {
  const NoiseConfig n = NoiseConfig::FromJson({{"scale_error_pct", 4}, {"heading_drift_deg_per_m", 0.1}}, "c.json");
  EXPECT_EQ(n.scale_error_pct, 4);
  EXPECT_EQ(n.heading_drift_deg_per_m, 0.1);
  EXPECT_EQ(NoiseConfig::FromJson(n.ToJson(), "again").heading_drift_deg_per_m, 0.1);
  EXPECT_EQ(n.Label(), "off=0m hdg=0deg step=0m/0deg feat=0px scale=4% drift=0.1deg/m");
  // Without drift the JSON is what it was before the keys existed.
  EXPECT_FALSE(NoiseConfig{}.ToJson().contains("scale_error_pct"));
  try {
    NoiseConfig::FromJson({{"heading_drift_deg_per_m", -0.1}}, "c.json: noise[2]");
    FAIL() << "a negative drift was accepted";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "c.json: noise[2]: key 'heading_drift_deg_per_m' must be a finite number >= 0");
  }
}

TEST(Noise, SubSegmentsHaveTheAskedLength) {
  Rng rng(9);
  for (int i = 0; i < 100; ++i) {
    const auto [a, b] = PickSubSegment(Arc(), 10, 20, rng);
    const double len = 0.3 * (b - a);
    EXPECT_GE(len, 10 - 0.3);
    EXPECT_LE(len, 20 + 0.3);
  }
  const auto [a, b] = PickSubSegment(Arc(), 100, 200, rng);  // longer than the trajectory
  EXPECT_EQ(a, 0);
  EXPECT_EQ(b, 100);
}

}  // namespace
}  // namespace alper::campaign
