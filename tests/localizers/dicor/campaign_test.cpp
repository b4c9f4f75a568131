// Monte-Carlo runs of the DICOR localiser on a synthetic study scene, fed the
// way the campaign engine feeds it (campaign::MakeNoisyTrajectory on random
// sub-segments, stop at the first estimate). Asserts the targets with
// tolerances for the number of runs a test can afford; `alper bench dicor
// --monte-carlo` measures them on more runs (docs/dicor.md).
#include <cmath>
#include <map>
#include <memory>

#include <gtest/gtest.h>

#include "campaign/noise.h"
#include "localizers/dicor/monte_carlo.h"
#include "localizers/dicor/synthetic.h"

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
  EXPECT_FALSE(first_estimate(30, 30, &e, &t));
  EXPECT_NE(e.reason.find("heading too uncertain: std 30.0 deg > 25.0 deg"), std::string::npos) << e.reason;
  ASSERT_TRUE(first_estimate(0.5, 0.5, &e, &t)) << e.reason;
  EXPECT_FALSE(e.has_yaw);
  EXPECT_LT((e.world_from_rover.translation() - t.translation()).norm(), 0.5);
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
