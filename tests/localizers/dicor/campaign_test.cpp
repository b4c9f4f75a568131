// Monte-Carlo runs of the DICOR localiser on a synthetic study scene, fed the
// way the campaign engine feeds it (campaign::MakeNoisyTrajectory on random
// sub-segments, stop at the first estimate). Asserts DICOR's targets with
// tolerances for the number of runs a test can afford; `alper bench dicor
// --monte-carlo` measures them on more runs (docs/dicor.md).
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "alper/campaign/noise.h"
#include "alper/testing/dicor/monte_carlo.h"
#include "alper/testing/dicor/synthetic.h"

namespace alper::dicor {
namespace {

const synth::StudyScene& Scene() {
  static const synth::StudyScene* s = new synth::StudyScene(
      synth::MakeStudyScene(synth::TerrainOptions(), synth::OrbitalOptions(), {45, 135}));
  return *s;
}

// One factory per rover sun elevation (the orbital sun is 45 deg).
const DicorFactory& Factory(double sun_elevation_deg) {
  static std::map<double, std::unique_ptr<DicorFactory>> cache;
  auto& f = cache[sun_elevation_deg];
  if (!f) {
    DicorOptions o;
    o.reject_uncertain = false;  // both policies from one pass (monte_carlo.h)
    const auto frames =
        synth::MakeLocalOrthos(Scene(), {sun_elevation_deg, 135}, {}, 1000);
    f = std::make_unique<DicorFactory>(Scene().orbital.image, Scene().orbital.georef,
                                       Scene().orbital.noise_sigma_dn, frames, o);
  }
  return *f;
}

MonteCarloStats Campaign(double sun_elevation_deg, double offset_m, double step_error_m, int runs,
                         uint64_t seed) {
  const std::vector<FramePose> gt = ToFramePoses(Scene().trajectory);
  campaign::NoiseConfig noise;
  noise.initial_offset_m = offset_m;
  noise.step_error_m = step_error_m;
  MonteCarloStats stats;
  for (int i = 0; i < runs; ++i) {
    Rng rng = Rng::ForStream(seed, i);
    const auto [first, last] = campaign::PickSubSegment(gt, 15, 40, rng);
    const campaign::NoisyTrajectory t = campaign::MakeNoisyTrajectory(gt, first, last, noise, rng);
    stats.Add(RunToFirstEstimate(Factory(sun_elevation_deg), t.inputs, t.truth));
  }
  std::printf("sun %g deg, offset %g m, step %g m: %s\n", sun_elevation_deg, offset_m,
              step_error_m, stats.Summary().c_str());
  return stats;
}

// With 100 runs, a true rate of 99 % reads below 96 % with probability
// < 2 % (binomial); 95 % reads below 90 % with probability < 3 %.
constexpr int kRuns = 100;

TEST(DicorCampaign, NominalSunLargestOffsetAndStepError) {
  const MonteCarloStats s = Campaign(45, 20, 0.3, kRuns, 1);
  EXPECT_EQ(s.raw_errors.size(), size_t(kRuns)) << "every run must reach an estimate";
  EXPECT_GE(s.RawSuccessRate(), 0.96);
  EXPECT_LE(s.RawMedian(), 0.25) << "median within one orbital pixel";
  EXPECT_GE(s.EstimationRate(), 0.9);
  // < 0.5 % is the target; with 100 runs one wrong estimate is allowed.
  EXPECT_LE(s.above_3m, 1);
}

TEST(DicorCampaign, NominalSunNoStepError) {
  const MonteCarloStats s = Campaign(45, 16, 0.0, kRuns, 2);
  EXPECT_GE(s.RawSuccessRate(), 0.96);
  EXPECT_LE(s.RawMedian(), 0.25);
}

TEST(DicorCampaign, LowSun20Degrees) {
  const MonteCarloStats s = Campaign(20, 20, 0.3, kRuns, 3);
  EXPECT_GE(s.RawSuccessRate(), 0.9);
  EXPECT_GE(s.EstimationRate(), 0.9);
  EXPECT_LE(s.above_3m, 1);
}

TEST(DicorCampaign, ZenithSun) {
  const MonteCarloStats s = Campaign(90, 20, 0.3, kRuns, 4);
  EXPECT_GE(s.RawSuccessRate(), 0.9);
  EXPECT_GE(s.EstimationRate(), 0.9);
  EXPECT_LE(s.above_3m, 1);
}

// The orbital map point-reflected through its centre (what `alper decoy`
// does to a dataset): the mosaic has no counterpart near the rover; the
// search still ends on an optimum, which the score-map analysis must refuse
// in every run, while the true map gives a fix in (nearly) every run.
TEST(DicorCampaign, AReflectedOrbitalMapGivesNoFix) {
  cv::Mat reflected;
  cv::flip(Scene().orbital.image, reflected, -1);
  const auto frames = synth::MakeLocalOrthos(Scene(), {45, 135}, {}, 1000);
  DicorOptions o;
  o.reject_uncertain = false;  // RunToFirstEstimate applies the rejection itself (monte_carlo.h)
  DicorFactory decoy(reflected, Scene().orbital.georef, Scene().orbital.noise_sigma_dn, frames, o);
  DicorFactory truth(Scene().orbital.image, Scene().orbital.georef, Scene().orbital.noise_sigma_dn, frames, o);
  const std::vector<FramePose> gt = ToFramePoses(Scene().trajectory);
  campaign::NoiseConfig noise;
  noise.initial_offset_m = 10;
  noise.step_error_m = 0.05;
  int true_fixes = 0, false_fixes = 0, unrejected = 0;
  for (int i = 0; i < 40; ++i) {
    Rng rng = Rng::ForStream(77, i);
    const auto [first, last] = campaign::PickSubSegment(gt, 15, 40, rng);
    const campaign::NoisyTrajectory t = campaign::MakeNoisyTrajectory(gt, first, last, noise, rng);
    MonteCarloStats a, b;
    a.Add(RunToFirstEstimate(truth, t.inputs, t.truth));
    b.Add(RunToFirstEstimate(decoy, t.inputs, t.truth));
    true_fixes += static_cast<int>(a.errors.size());
    false_fixes += static_cast<int>(b.errors.size());
    unrejected += static_cast<int>(b.raw_errors.size());
  }
  std::printf("true map: %d fixes of 40; reflected map: %d (%d optima without the rejection)\n", true_fixes,
              false_fixes, unrejected);
  EXPECT_GE(true_fixes, 38);
  EXPECT_GE(unrejected, 30);  // the search finds an optimum on the decoy: the analysis refuses it
  EXPECT_EQ(false_fixes, 0);
}

TEST(DicorLocalizer, AnOptimumIsReturnedOnlyOnceConfirmed) {
  // Along the truth + 7 m: the buffer fills, the first accepted optimum waits
  // for a new buffer entry that agrees, then the estimate comes.
  DicorOptions o;  // reject_uncertain, confirmations = 1
  const auto frames = synth::MakeLocalOrthos(Scene(), {45, 135}, {}, 1000);
  const DicorFactory f(Scene().orbital.image, Scene().orbital.georef,
                       Scene().orbital.noise_sigma_dn, frames, o);
  auto run = f.NewDicorRun(0);
  std::vector<std::string> reasons;
  double distance = 0;
  int estimate_frame = -1;
  for (int i = 0; i < 60 && estimate_frame < 0; ++i) {
    const Pose2 t = Scene().trajectory[i];
    if (i > 0) distance += (t.translation() - Scene().trajectory[i - 1].translation()).norm();
    loc::LocalizerInput in;
    in.frame = i;
    in.world_from_rover = Pose2(t.x + 7.0, t.y, t.yaw);
    in.covariance = Eigen::Vector3d(49, 49, 1e-4).asDiagonal();
    in.distance_m = distance;
    const loc::LocalizerEstimate e = run->Process(in);
    if (e.estimated) {
      estimate_frame = i;
      EXPECT_LT((e.world_from_rover.translation() - t.translation()).norm(), 0.25);
      EXPECT_EQ(run->last_report().confirmations, 1);
    } else {
      reasons.push_back(e.reason);
    }
  }
  ASSERT_GE(estimate_frame, 0) << (reasons.empty() ? "" : reasons.back());
  ASSERT_FALSE(reasons.empty());
  EXPECT_NE(reasons.front().find("buffer filling"), std::string::npos) << reasons.front();
  EXPECT_NE(reasons.back().find("unconfirmed optimum"), std::string::npos) << reasons.back();
}

// DICOR searches the heading within 3 input heading stds: with dead
// reckoning from a start 10 or 20 deg off it finds the position within
// 0.5 m and the heading within 1.5 deg (a mosaic laid out with the input
// heading gave fixes metres off there); past max_heading_sigma_deg it says
// so. With a heading std below a search step it keeps the input heading.
TEST(DicorLocalizer, EstimatesTheHeadingWhenItIsUncertain) {
  const auto frames = synth::MakeLocalOrthos(Scene(), {45, 135}, {}, 1000);
  auto first_estimate = [&](double heading_error_deg, double heading_sigma_deg, loc::LocalizerEstimate* out,
                            Pose2* truth) {
    DicorOptions o;
    const DicorFactory f(Scene().orbital.image, Scene().orbital.georef, Scene().orbital.noise_sigma_dn, frames, o);
    auto run = f.NewDicorRun(0);
    double distance = 0;
    for (int i = 0; i < 60; ++i) {
      const Pose2 t = Scene().trajectory[i];
      if (i > 0) distance += (t.translation() - Scene().trajectory[i - 1].translation()).norm();
      loc::LocalizerInput in;
      in.frame = i;
      // Dead reckoning from a start pose 3.6 m and heading_error_deg off:
      // the whole path turned about the start.
      const Pose2 start = Scene().trajectory[0];
      const Pose2 drift = Pose2(3.0, -2.0, 0) * start * Pose2(0, 0, DegToRad(heading_error_deg)) * start.Inverse();
      in.world_from_rover = drift * t;
      in.covariance = Eigen::Vector3d(25, 25, std::pow(DegToRad(heading_sigma_deg), 2)).asDiagonal();
      in.distance_m = distance;
      *out = run->Process(in);
      *truth = t;
      if (out->estimated) return true;
    }
    return false;
  };
  loc::LocalizerEstimate e;
  Pose2 t;
  for (const double heading : {10.0, -20.0}) {
    ASSERT_TRUE(first_estimate(heading, std::abs(heading), &e, &t)) << heading << ": " << e.reason;
    EXPECT_TRUE(e.has_yaw);
    EXPECT_LT((e.world_from_rover.translation() - t.translation()).norm(), 0.5) << heading;
    EXPECT_LT(std::abs(RadToDeg(WrapAngle(e.world_from_rover.yaw - t.yaw))), 1.5) << heading;
    EXPECT_GT(e.covariance(2, 2), 0);
  }
  // 12 deg, between two screening steps and off the refinement's grid: the
  // heading within 0.5 deg (the input's error is 24 times that).
  ASSERT_TRUE(first_estimate(12.0, 12.0, &e, &t)) << e.reason;
  EXPECT_TRUE(e.has_yaw);
  EXPECT_LT(std::abs(RadToDeg(WrapAngle(e.world_from_rover.yaw - t.yaw))), 0.5);
  EXPECT_LT((e.world_from_rover.translation() - t.translation()).norm(), 0.25);
  EXPECT_FALSE(first_estimate(30, 30, &e, &t));
  EXPECT_NE(e.reason.find("heading too uncertain: std 30.0 deg > 25.0 deg"), std::string::npos) << e.reason;
  ASSERT_TRUE(first_estimate(0.5, 0.5, &e, &t)) << e.reason;
  EXPECT_FALSE(e.has_yaw);
  EXPECT_LT((e.world_from_rover.translation() - t.translation()).norm(), 0.5);
}

// Ground that looks the same turned by 30 deg about a point (a texture
// averaged over 12 turns about it): each turn of the mosaic matches at its
// own shift, so the heading is ambiguous and DICOR must say so instead of
// picking one. A position-only search, or a heading search without the
// distinct-turn test, returns a fix here.
TEST(DicorLocalizer, ARotationallyAmbiguousGroundIsRefused) {
  const Georef g{-40.0, 40.0, 0.25, 320, 320};
  Rng rng(21);
  cv::Mat1f noise(400, 400);
  for (float& v : noise) v = static_cast<float>(rng.Normal(0, 1));
  cv::Mat1f h;
  cv::GaussianBlur(noise, h, cv::Size(0, 0), 2.0);  // a 0.5 m-grained texture on 0.25 m px
  const Eigen::Vector2d centre(0, 0);
  auto texture = [&](double x, double y) {  // h over a 100 m square at 0.25 m, bilinear
    const double c = (x + 50) / 0.25 - 0.5, r = (50 - y) / 0.25 - 0.5;
    const int c0 = std::clamp(static_cast<int>(std::floor(c)), 0, h.cols - 2);
    const int r0 = std::clamp(static_cast<int>(std::floor(r)), 0, h.rows - 2);
    const double fc = c - c0, fr = r - r0;
    return (1 - fr) * ((1 - fc) * h(r0, c0) + fc * h(r0, c0 + 1)) + fr * ((1 - fc) * h(r0 + 1, c0) + fc * h(r0 + 1, c0 + 1));
  };
  auto ground = [&](const Eigen::Vector2d& p) {
    const Eigen::Vector2d d = p - centre;
    double v = 0;
    for (int k = 0; k < 12; ++k) {
      const double a = k * M_PI / 6, ca = std::cos(a), sa = std::sin(a);
      v += texture(centre.x() + ca * d.x() - sa * d.y(), centre.y() + sa * d.x() + ca * d.y());
    }
    return 100.0 + 60.0 * v / std::sqrt(12.0);
  };
  cv::Mat1f orbital(g.height, g.width);
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c)
      orbital(r, c) = static_cast<float>(ground(g.PixelToWorld(c, r)) + rng.Normal(0, 1.0));
  // A straight 15 m drive passing 8-12 m from the centre; each frame sees
  // 1-9 m ahead, 4 m to each side.
  std::vector<Pose2> drive;
  for (int i = 0; i < 50; ++i) drive.emplace_back(-7.0 + 0.3 * i, -10.0 + 0.06 * i, 0.2);
  std::vector<LocalOrtho> frames(drive.size());
  for (size_t i = 0; i < drive.size(); ++i) {
    Raster& im = frames[i].image;
    im.georef = Georef{1.0, 4.0, 0.25, 32, 32};
    im.data = cv::Mat1f(32, 32);
    for (int r = 0; r < 32; ++r)
      for (int c = 0; c < 32; ++c) {
        const Eigen::Vector2d p_l = im.georef.PixelToWorld(c, r);
        im.data(r, c) = static_cast<float>(ground(drive[i] * p_l) + rng.Normal(0, 1.5));
      }
  }
  DicorOptions o;
  const DicorFactory f(orbital, g, 1.0, frames, o);
  auto run = f.NewDicorRun(0);
  double distance = 0;
  int ambiguous = 0;
  for (size_t i = 0; i < drive.size(); ++i) {
    if (i > 0) distance += (drive[i].translation() - drive[i - 1].translation()).norm();
    loc::LocalizerInput in;
    in.frame = static_cast<int>(i);
    in.world_from_rover = drive[i];  // exact: only the ground can mislead
    in.covariance = Eigen::Vector3d(25, 25, std::pow(DegToRad(12.0), 2)).asDiagonal();
    in.distance_m = distance;
    const loc::LocalizerEstimate e = run->Process(in);
    EXPECT_FALSE(e.estimated) << "frame " << i << ": a fix on ambiguous ground";
    ambiguous += e.reason.find("ambiguous heading") != std::string::npos;
  }
  EXPECT_GE(ambiguous, 10) << run->last_report().reason;
  // The same drive without the heading search (its std below a step) finds
  // the position: the refusal above comes from the heading alone.
  auto plain = f.NewDicorRun(0);
  bool found = false;
  distance = 0;
  for (size_t i = 0; i < drive.size() && !found; ++i) {
    if (i > 0) distance += (drive[i].translation() - drive[i - 1].translation()).norm();
    loc::LocalizerInput in;
    in.frame = static_cast<int>(i);
    in.world_from_rover = drive[i];
    in.covariance = Eigen::Vector3d(25, 25, std::pow(DegToRad(0.5), 2)).asDiagonal();
    in.distance_m = distance;
    found = plain->Process(in).estimated;
  }
  EXPECT_TRUE(found) << plain->last_report().reason;
}

TEST(DicorLocalizer, AFrameWithoutOrthoimageGivesNoEstimate) {
  const DicorFactory& f = Factory(45);
  auto run = f.NewDicorRun(0);
  loc::LocalizerInput in;
  in.frame = f.frame_count() + 3;
  const loc::LocalizerEstimate e = run->Process(in);
  EXPECT_FALSE(e.estimated);
  EXPECT_NE(e.reason.find("no local orthoimage"), std::string::npos) << e.reason;
}

}  // namespace
}  // namespace alper::dicor
