#include "campaign/noise.h"

#include <cmath>

#include <gtest/gtest.h>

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
