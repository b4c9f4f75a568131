#include "alper/localizers/cm/local_network.h"

#include <cmath>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/rng.h"

namespace alper::cm {
namespace {

RockCandidate Cand(const Eigen::Vector2d& p, double sigma = 0.05) {
  RockCandidate c;
  c.point_in_level = p;
  c.sigma_m = sigma;
  c.diameter_m = 0.5;
  c.height_m = 0.2;
  c.range_m = p.norm();
  return c;
}

// A rock seen from 20 poses along a straight drive: one landmark, 20
// observations, its position the inverse-variance mean (error ~ 0.05/sqrt(20)).
TEST(LocalNetwork, ReobservationsMergeIntoOneLandmark) {
  LocalNetworkOptions o;
  o.drift.position_sigma_per_sqrt_m = 0;  // no drift: pure averaging
  o.drift.systematic_per_m = 0;
  o.drift.heading_sigma_per_sqrt_m = 0;
  LocalNetwork net(o);
  Rng rng(1);
  const Eigen::Vector2d rock_in_world(10, 3);
  for (int k = 0; k < 20; ++k) {
    const Pose2 pose(0.3 * k, 0, 0);
    const Eigen::Vector2d in_level = pose.Inverse() * rock_in_world + 0.05 * Eigen::Vector2d(rng.Normal(), rng.Normal());
    net.Update(pose, Eigen::Matrix3d::Zero(), 0.3 * k, {Cand(in_level)});
  }
  ASSERT_EQ(net.landmarks().size(), 1u);
  const LocalLandmark& l = net.landmarks()[0];
  EXPECT_EQ(l.observations, 20);
  // 4 sigma of the mean of 20 draws of 0.05 m per axis.
  EXPECT_LT((l.point_in_odom - rock_in_world).norm(), 4 * 0.05 / std::sqrt(20.0) * std::sqrt(2.0));
  EXPECT_NEAR(std::sqrt(l.measurement_var), 0.05 / std::sqrt(20.0), 1e-9);
  EXPECT_EQ(net.NumConfirmed(), 1);
}

// Variances follow the drift model: V grows by a^2 per metre, the rover
// variance of a landmark seen d metres ago is meas + a^2 d + (b d)^2 +
// W-lever; landmarks beyond max_relative_sigma_m are dropped.
TEST(LocalNetwork, UncertaintyGrowsWithDistanceAndOldLandmarksGo) {
  LocalNetworkOptions o;
  o.drift.position_sigma_per_sqrt_m = 0.1;
  o.drift.systematic_per_m = 0.02;
  o.drift.heading_sigma_per_sqrt_m = 0;
  o.drift.use_input_covariance = false;
  o.min_observations = 1;
  o.max_relative_sigma_m = 1.0;
  LocalNetwork net(o);
  net.Update(Pose2(0, 0, 0), Eigen::Matrix3d::Zero(), 0.0, {Cand({5, 0})});
  for (int k = 1; k <= 10; ++k) net.Update(Pose2(k, 0, 0), Eigen::Matrix3d::Zero(), k, {});
  ASSERT_EQ(net.landmarks().size(), 1u);
  const LocalConstellation c = net.Constellation();
  const double want = 0.05 * 0.05 + 0.01 * 10 + std::pow(0.02 * 10, 2);
  EXPECT_NEAR(c.RoverVariance(0), want, 1e-12);
  // sigma reaches 1 m after d = 38.98 m (0.0025 + 0.01 d + 0.0004 d^2 = 1).
  for (int k = 11; k <= 38; ++k) net.Update(Pose2(k, 0, 0), Eigen::Matrix3d::Zero(), k, {});
  EXPECT_EQ(net.landmarks().size(), 1u);
  net.Update(Pose2(39, 0, 0), Eigen::Matrix3d::Zero(), 39, {});
  EXPECT_TRUE(net.landmarks().empty());
}

// Panoramas: three acquisitions in one place, then 1.75 m on. A rock seen in
// one pan of each panorama is seen again only 1.75 m later, past the 1.5 m
// timeout of continuous acquisitions: the timeout follows the longest step
// between acquisitions (2.2 of them), so the rock is confirmed at its third
// panorama; with that rule off it is dropped at every step and never is.
TEST(LocalNetwork, UnconfirmedLandmarksWaitForTheNextPanorama) {
  for (const double steps : {2.2, 0.0}) {
    LocalNetworkOptions o;
    o.unconfirmed_timeout_steps = steps;
    LocalNetwork net(o);
    const Eigen::Vector2d rock_in_world(6, 2);
    int frame = 0;
    for (int pano = 0; pano < 3; ++pano)
      for (int pan = 0; pan < 3; ++pan, ++frame) {
        const Pose2 pose(1.75 * pano, 0, 0);
        std::vector<RockCandidate> seen;
        if (pan == 1) seen.push_back(Cand(pose.Inverse() * rock_in_world));
        net.Update(pose, Eigen::Matrix3d::Zero(), 1.75 * pano, seen);
      }
    SCOPED_TRACE(steps);
    EXPECT_EQ(net.NumConfirmed(), steps > 0 ? 1 : 0);
    EXPECT_EQ(net.landmarks().size(), 1u);  // the last panorama's sighting, in both cases
  }
}

// The clocks read the relative drift from the input covariance in both
// conventions: a plain diagonal random walk (campaign/noise.cpp) and a full
// propagation whose growth mostly comes from the heading uncertainty (which
// is not a relative error): both give the random-walk variance.
TEST(LocalNetwork, ClocksFromTheInputCovariance) {
  for (const bool propagate : {false, true}) {
    LocalNetworkOptions o;
    o.drift.position_sigma_per_sqrt_m = 0;
    o.drift.heading_sigma_per_sqrt_m = 0;
    LocalNetwork net(o);
    const double q = 0.05 * 0.05;  // per axis and step
    Eigen::Matrix3d cov = Eigen::Vector3d(25, 25, std::pow(DegToRad(20), 2)).asDiagonal();
    Pose2 pose(0, 0, 0.3);
    for (int k = 0; k <= 50; ++k) {
      if (k > 0) {
        const Pose2 step(0.3, 0, 0);
        if (propagate) {
          Eigen::Matrix3d j = Eigen::Matrix3d::Identity();
          const Eigen::Vector2d d = pose.rotation() * step.translation();
          j(0, 2) = -d.y();
          j(1, 2) = d.x();
          cov = j * cov * j.transpose();
        }
        cov(0, 0) += q;
        cov(1, 1) += q;
        pose = pose * step;
      }
      net.Update(pose, cov, 0.3 * k, {});
    }
    EXPECT_NEAR(net.Constellation().clock_var, 50 * q, 0.05 * 50 * q) << (propagate ? "propagated" : "diagonal");
  }
}

// A systematic drift (5 %, 0.15 deg/m) displaces a landmark relative to the
// rover by about (0.005 + 0.05) D + rate D^2 / 2 over the D metres driven
// since it was seen, however far the rover had driven before; its absolute
// error, in the covariance, grows with the distance squared. With the
// input's odometry error model the network keeps a landmark seen 5.4 m ago
// at 20 m driven (0.36 m of drift); from the covariance's growth alone it
// was 1.5 m "uncertain" and dropped.
TEST(LocalNetwork, SystematicDriftCountsTheDistanceBetweenObservations) {
  const double scale = 0.05, rate = DegToRad(0.15);
  for (const bool known : {true, false}) {
    LocalNetworkOptions o;
    o.min_observations = 1;
    LocalNetwork net(o);
    for (int k = 0; k <= 87; ++k) {
      const double dist = 0.3 * k;
      const double sys = scale * dist + 0.5 * rate * dist * dist;
      loc::LocalizerInput in;
      in.world_from_rover = Pose2(dist, 0, 0);
      in.covariance = Eigen::Vector3d(4 + sys * sys, 4 + sys * sys, 0.01 + std::pow(rate * dist, 2)).asDiagonal();
      in.distance_m = dist;
      in.odometry.known = known;
      in.odometry.scale_sigma = scale;
      in.odometry.heading_rate_sigma = rate;
      std::vector<RockCandidate> seen;
      if (k == 69) seen.push_back(Cand({3, 1}));  // at 20.7 m, 3 m ahead
      net.Update(in, seen);
    }
    if (!known) {
      EXPECT_TRUE(net.landmarks().empty());
      continue;
    }
    ASSERT_EQ(net.landmarks().size(), 1u);
    const LocalConstellation c = net.Constellation();
    const double ds = 0.3 * (87 - 69);
    const double shift = (o.drift.systematic_per_m + scale) * ds + 0.5 * rate * ds * ds;
    const double lever2 = (c.points[0] - c.odom_from_rover.translation()).squaredNorm();
    const double random = std::pow(o.drift.position_sigma_per_sqrt_m, 2) * ds +
                          std::pow(o.drift.heading_sigma_per_sqrt_m, 2) * ds * lever2;
    EXPECT_NEAR(c.RoverVariance(0), 0.05 * 0.05 + shift * shift + std::pow(rate * ds, 2) * lever2 + random, 1e-9);
  }
}

// A random walk of 10 cm per axis and step (the campaigns' 15 cm level),
// rocks seen again from step to step with 3 cm of noise: correcting each
// step from the rocks it sees again, the network keeps the rocks' true
// geometry (pairwise distances 9 cm r.m.s. off over 12 m driven, 30 cm
// without) and its clock grows by what remains uncertain of the steps
// (7.5 cm accumulated, against 63 cm without).
TEST(LocalNetwork, StepsCorrectedFromRocksSeenAgain) {
  double rms[2], clock[2];
  for (const bool correct : {true, false}) {
    LocalNetworkOptions o;
    o.correct_steps = correct;
    o.min_observations = 1;
    LocalNetwork net(o);
    Rng rng(3);
    std::vector<Eigen::Vector2d> rocks;
    for (int i = 0; i < 60; ++i) rocks.push_back({rng.Uniform(0, 20), rng.Uniform(-4, 4)});
    Pose2 truth(0, 0, 0), odo(0, 0, 0);
    const double sigma = 0.1, step = 0.3;
    double var = 0;
    for (int k = 0; k <= 40; ++k) {
      if (k > 0) {
        truth = truth * Pose2(step, 0, 0);
        odo = odo * Pose2(step + sigma * rng.Normal(), sigma * rng.Normal(), 0);
        var += sigma * sigma;
      }
      loc::LocalizerInput in;
      in.world_from_rover = odo;
      in.covariance = Eigen::Vector3d(1 + var, 1 + var, 0.01).asDiagonal();
      in.distance_m = step * k;
      in.odometry.known = true;
      in.odometry.random_var_xy = var;
      std::vector<RockCandidate> seen;
      for (const auto& r : rocks) {
        const Eigen::Vector2d p = truth.Inverse() * r;
        if (p.x() < 1 || p.x() > 6) continue;
        RockCandidate c = Cand(p + 0.03 * Eigen::Vector2d(rng.Normal(), rng.Normal()), 0.03);
        seen.push_back(c);
      }
      net.Update(in, seen);
    }
    // The network's pairwise distances against the rocks' (each landmark
    // paired with its nearest rock through the final pose).
    const auto& lms = net.landmarks();
    const Pose2 world_from_odom = truth * odo.Inverse();
    std::vector<Eigen::Vector2d> mine, true_pos;
    for (const auto& l : lms) {
      if (l.observations < 3) continue;
      const Eigen::Vector2d w = world_from_odom * l.point_in_odom;
      size_t best = 0;
      for (size_t r = 1; r < rocks.size(); ++r)
        if ((rocks[r] - w).squaredNorm() < (rocks[best] - w).squaredNorm()) best = r;
      mine.push_back(l.point_in_odom);
      true_pos.push_back(rocks[best]);
    }
    ASSERT_GE(mine.size(), 20u);
    double sum = 0;
    int pairs = 0;
    for (size_t i = 0; i < mine.size(); ++i)
      for (size_t j = i + 1; j < mine.size(); ++j, ++pairs)
        sum += std::pow((mine[i] - mine[j]).norm() - (true_pos[i] - true_pos[j]).norm(), 2);
    rms[correct ? 0 : 1] = std::sqrt(sum / pairs);
    clock[correct ? 0 : 1] = net.Constellation().clock_var;
  }
  EXPECT_LT(rms[0], 0.12);
  EXPECT_GT(rms[1], 0.25);
  EXPECT_LT(clock[0], 0.05 * clock[1]);
  EXPECT_LT(rms[0], 2 * std::sqrt(clock[0])) << "a clock more confident than the geometry it keeps";
}

// The extraction splits a rock into fragments (cm_nominal: 36 % of the
// rock-frames, 0.15-0.8 m apart): fragments of one frame are fused into one
// candidate, and landmarks started by fragments of different frames merge.
// Without it one rock becomes several landmarks, and matching, one orbital
// rock per local landmark, counts all but one as unmatched.
TEST(LocalNetwork, FragmentsOfOneRockAreOneLandmark) {
  for (const double radius : {0.0, 0.6}) {
    LocalNetworkOptions o;
    o.fragment_radius_m = radius;
    LocalNetwork net(o);
    RockCandidate a = Cand({5, 0.2}), b = Cand({5, -0.15}), far = Cand({5, 2.5});
    a.diameter_m = b.diameter_m = 0.25;
    a.area_m2 = b.area_m2 = 0.04;
    net.Update(Pose2(0, 0, 0), Eigen::Matrix3d::Zero(), 0.0, {a, b, far});
    EXPECT_EQ(net.landmarks().size(), radius > 0 ? 2u : 3u);
    if (radius > 0) {
      const LocalLandmark& l = net.landmarks()[0];
      EXPECT_NEAR(l.point_in_odom.y(), 0.025, 1e-9);
      EXPECT_NEAR(l.diameter_m, 0.6, 1e-9);  // the union's extent: 0.35 m apart + 0.25 m
    }
    // The next frame sees the rock 0.45 m off (beyond the merge gate), then
    // the first place again: one landmark with both observations.
    net.Update(Pose2(0.3, 0, 0), Eigen::Matrix3d::Zero(), 0.3, {Cand({4.7 + 0.45, 0.025})});
    EXPECT_EQ(net.landmarks().size(), radius > 0 ? 2u : 4u);
    if (radius > 0) {
      EXPECT_EQ(net.landmarks()[0].observations, 2);
    }
  }
}

TEST(LocalNetwork, BadInput) {
  LocalNetwork net;
  RockCandidate bad = Cand({1, 1});
  bad.sigma_m = 0;
  EXPECT_THROW(net.Update(Pose2(), Eigen::Matrix3d::Zero(), 0, {bad}), Error);
  EXPECT_THROW(net.Update(Pose2(NAN, 0, 0), Eigen::Matrix3d::Zero(), 0, {}), Error);
  LocalNetworkOptions o;
  o.min_observations = 0;
  EXPECT_THROW(LocalNetwork{o}, Error);
}

}  // namespace
}  // namespace alper::cm
