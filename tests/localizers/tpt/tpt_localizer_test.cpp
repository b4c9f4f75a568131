// The TPT board segment on the rendered fixture (7 frames, 3 m drive):
// initial pose from the operator's tie-points, tracking along the drive,
// degraded and refused estimates, tie-point files, determinism.
#include "alper/localizers/tpt/tpt.h"

#include <cmath>
#include <cstdio>
#include <set>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/localizers/tpt/operator.h"
#include "alper/tests/core/test_dataset.h"
#include "alper/tests/localizers/tpt/tpt_test_data.h"

namespace alper::tpt {
namespace {

const Dataset& Data() { return testing::SmallDataset(); }

// The heading gate of the test below: lower than the default so that the
// fixture, whose rocks are near, has fits to refuse.
constexpr double kGateDeg = 3.0;

const TptFactory& Factory() {
  static const TptFactory factory(Data(), TptOptions());
  return factory;
}

Pose2 Truth(int frame) { return Data().poses()[frame].world_from_rover.ToPose2(); }
double XyError(const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }
double YawErrorDeg(const Pose2& a, const Pose2& b) { return std::abs(RadToDeg(WrapAngle(a.yaw - b.yaw))); }

// The input of frame f: the truth moved by an initial error, then the true
// increments scaled by (1 + drift) (dead reckoning with a scale error).
loc::LocalizerInput Input(int f, double offset_m, double heading_deg, double drift) {
  const Pose2 start = Truth(0);
  Pose2 in(start.x + offset_m * 0.6, start.y - offset_m * 0.8, start.yaw + DegToRad(heading_deg));
  double distance = 0;
  for (int k = 1; k <= f; ++k) {
    Pose2 step = Truth(k - 1).Inverse() * Truth(k);
    distance += std::hypot(step.x, step.y);
    step.x *= 1 + drift;
    step.y *= 1 + drift;
    in = in * step;
  }
  loc::LocalizerInput i;
  i.frame = f;
  i.t = Data().poses()[f].t;
  i.world_from_rover = in;
  const double var = offset_m * offset_m + std::pow(drift * distance, 2);
  i.covariance = Eigen::Vector3d(var, var, std::pow(DegToRad(heading_deg), 2)).asDiagonal();
  i.distance_m = distance;
  return i;
}

TEST(TptLocalizer, InitialPoseFromThreeToFiveTiePointsAtTenPixels) {
  // The paper's first campaign part (Figure 6): the first estimate with 10 px
  // clicks. 40 operators; orbital clicks exact (orbital noise is another axis).
  for (int n : {3, 5}) {
    TptOptions o;
    o.operator_sim.num_tie_points = n;
    o.pose.report_degraded = true;  // a fit that lost tie-points is counted apart
    const TptFactory factory(Data(), o);
    double sum_xy = 0, sum_yaw = 0;
    int degraded = 0, refused = 0;
    const int runs = 40;
    for (int run = 0; run < runs; ++run) {
      Rng rng = Rng::ForStream(101, run);
      auto loc = factory.NewTptRun(0, rng, {10.0, 0.0});
      const loc::LocalizerEstimate e = loc->Process(Input(0, 5.0, 5.0, 0));
      // A constellation read on the wrong rocks is refused (pose.consistency_probability),
      // and a fit that does not know its heading (pose.max_heading_sigma_deg).
      if (!e.estimated && (e.reason.rfind("inconsistent fit", 0) == 0 ||
                           e.reason.rfind("heading too uncertain", 0) == 0)) {
        ++refused;
        continue;
      }
      ASSERT_TRUE(e.estimated) << e.reason;
      // All tie-points, or all but those rejected as breaking the
      // constellation or as outliers of the fit (then degraded below 3).
      EXPECT_LE(e.inliers, n);
      EXPECT_EQ(e.degraded, e.inliers < 3);
      degraded += e.degraded;
      sum_xy += XyError(e.world_from_rover, Truth(0));
      sum_yaw += YawErrorDeg(e.world_from_rover, Truth(0));
    }
    const int estimates = runs - refused;
    std::printf("%d tie-points, 10 px: mean error %.3f m, %.2f deg (input 5 m, 5 deg), %d/%d "
                "degraded by a rejected tie-point, %d refused as inconsistent\n",
                n, sum_xy / estimates, sum_yaw / estimates, degraded, runs, refused);
    EXPECT_LE(degraded, runs / 10) << "rejections are rare";
    EXPECT_LE(refused, runs / 8) << "refusals are rare (1/40 with 3 or 5 tie-points, measured)";
    // TPT's targets (the paper: < 0.5 m, 1.5 deg).
    EXPECT_LE(sum_xy / estimates, 0.3) << n << " tie-points";
    EXPECT_LE(sum_yaw / estimates, 1.0) << n << " tie-points";
  }
}

TEST(TptLocalizer, AConstellationThatDoesNotFitIsRefused) {
  // Exact clicks, but the orbital tie-points spread 30 % wider about their
  // centroid: every pair is broken alike (no single culprit for the
  // constellation check), the fit's residuals approach a metre. The clicks
  // state 1 px: read as neighbouring rocks that suit the wider constellation
  // (the readings' prior was a fixed 10 px), the fit passed 2.4 m off.
  TptOptions o;
  o.operator_sim.num_tie_points = 5;
  const TptFactory factory(Data(), o);
  Rng rng = Rng::ForStream(303, 0);
  TiePointSet set = factory.SimulateTiePoints(0, rng, {0.0, 0.0});
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  int ties = 0;
  for (const TiePoint& p : set.points)
    if (p.has_feature) centre += p.point_in_world, ++ties;
  ASSERT_GE(ties, 4);
  centre /= ties;
  for (TiePoint& p : set.points)
    if (p.has_feature) p.point_in_world = centre + 1.3 * (p.point_in_world - centre);
  const loc::LocalizerEstimate refused =
      factory.NewRunWithTiePoints(0, set)->Process(Input(0, 5.0, 5.0, 0));
  EXPECT_FALSE(refused.estimated) << "accepted " << XyError(refused.world_from_rover, Truth(0)) << " m off";
  EXPECT_EQ(refused.reason.rfind("inconsistent fit: chi2 ", 0), 0u) << refused.reason;
  // Without the check the same tie-points give an estimate, metres off (its
  // heading sigma, 4.1 deg, is just beyond pose.max_heading_sigma_deg).
  o.pose.consistency_probability = 0;
  o.pose.max_heading_sigma_deg = 0;
  const TptFactory unchecked(Data(), o);
  const loc::LocalizerEstimate e =
      unchecked.NewRunWithTiePoints(0, set)->Process(Input(0, 5.0, 5.0, 0));
  ASSERT_TRUE(e.estimated) << e.reason;
  std::printf("30 %% wider constellation: %s; unchecked %.2f m off\n", refused.reason.c_str(),
              XyError(e.world_from_rover, Truth(0)));
  EXPECT_GT(XyError(e.world_from_rover, Truth(0)), 0.5);
}

TEST(TptLocalizer, TheRigidFitChoosesTheReadingsOfTheClicks) {
  // The same clicks (5 tie-points, 10 px, 300 operators over the fixture's
  // frames) read twice: by the distances between tie-points alone
  // (pose.reading_shortlist 1), and by the default, the shortlisted
  // combinations re-ranked by the prior plus the rigid fit's chi2 with the
  // stereo and click covariances. The distances weigh a far rock's along-ray
  // stereo error as if it were the 0.17 m of extent and orbital sigma, and
  // prefer a neighbouring rock whose distances happen to fit better.
  TptOptions o;
  o.pose.reading_shortlist = 1;
  const TptFactory by_distances(Data(), o);
  struct Sum {
    double yaw = 0, xy = 0;
    int n = 0, beyond_2deg = 0, read = 0, misread = 0;
  } old_sum, new_sum;
  for (int run = 0; run < 300; ++run) {
    const int frame = run % Data().frame_count();
    Rng rng = Rng::ForStream(404, run);
    const TiePointSet set = Factory().SimulateTiePoints(frame, rng, {10.0, 0.0});
    const loc::LocalizerInput in = Input(frame, 5.0, 5.0, 0);
    for (auto [factory, sum] : {std::pair{&Factory(), &new_sum}, std::pair{&by_distances, &old_sum}}) {
      auto loc = factory->NewRunWithTiePoints(frame, set);
      const loc::LocalizerEstimate e = loc->Process(in);
      // Where each tie-point was read, against its rock (the true pose).
      for (const FeatureView& f : loc->features()) {
        const Eigen::Vector2d p_w = Truth(frame) * (in.world_from_rover.Inverse() *
                                                    Eigen::Vector2d(f.point_in_odometry.head<2>()));
        for (const Rock& r : Data().rocks())
          if (f.from_operator && r.id == f.landmark_id) sum->misread += (p_w - Eigen::Vector2d(r.x, r.y)).norm() > 0.5;
        sum->read += f.from_operator;
      }
      if (!e.estimated || e.degraded) continue;
      const double yaw = YawErrorDeg(e.world_from_rover, Truth(frame));
      sum->yaw += yaw;
      sum->xy += XyError(e.world_from_rover, Truth(frame));
      sum->beyond_2deg += yaw > 2;
      ++sum->n;
    }
  }
  for (const Sum* s : {&old_sum, &new_sum})
    std::printf("readings by the %s: %d of %d more than 0.5 m from their rock; %d estimates, %.3f m, "
                "%.2f deg, %d beyond 2 deg\n",
                s == &old_sum ? "distances" : "fit", s->misread, s->read, s->n, s->xy / s->n, s->yaw / s->n,
                s->beyond_2deg);
  // Measured: 189 -> 175 of ~1490 tie-points misread, 294 -> 300 estimates
  // (fewer refused as inconsistent), 0.76 -> 0.63 deg, 22 -> 12 beyond 2 deg.
  EXPECT_LT(new_sum.misread, old_sum.misread);
  EXPECT_GE(new_sum.n, old_sum.n) << "the fit's choice refuses no more";
  EXPECT_LT(new_sum.yaw / new_sum.n, 0.9 * old_sum.yaw / old_sum.n);
  EXPECT_LE(3 * new_sum.beyond_2deg, 2 * old_sum.beyond_2deg) << "the tail shrinks by a third at least";
}

TEST(TptLocalizer, AFitThatDoesNotKnowItsHeadingIsRefused) {
  // 3 tie-points, 10 px, 300 operators over the fixture's frames, with and
  // without pose.max_heading_sigma_deg: what the gate refuses must be the
  // runs whose heading the ungated fit got wrong, not a random share.
  TptOptions o;
  o.operator_sim.num_tie_points = 3;
  o.pose.max_heading_sigma_deg = 0;
  const TptFactory ungated(Data(), o);
  o.pose.max_heading_sigma_deg = kGateDeg;
  const TptFactory gated(Data(), o);
  double kept_sum = 0, refused_sum = 0;
  int kept = 0, refused = 0;
  for (int run = 0; run < 300; ++run) {
    const int frame = run % Data().frame_count();
    Rng rng = Rng::ForStream(505, run);
    const TiePointSet set = ungated.SimulateTiePoints(frame, rng, {10.0, 0.0});
    const loc::LocalizerInput in = Input(frame, 5.0, 5.0, 0);
    const loc::LocalizerEstimate free = ungated.NewRunWithTiePoints(frame, set)->Process(in);
    const loc::LocalizerEstimate e = gated.NewRunWithTiePoints(frame, set)->Process(in);
    if (!free.estimated || free.degraded) continue;
    const double yaw = YawErrorDeg(free.world_from_rover, Truth(frame));
    if (e.estimated) {
      EXPECT_EQ(e.world_from_rover.yaw, free.world_from_rover.yaw) << "the gate changes no estimate";
      kept_sum += yaw;
      ++kept;
    } else {
      EXPECT_EQ(e.reason.rfind("heading too uncertain: sigma ", 0), 0u) << e.reason;
      refused_sum += yaw;
      ++refused;
    }
  }
  std::printf("heading gate %.1f deg: %d kept, %.2f deg; %d refused, %.2f deg without the gate\n", kGateDeg,
              kept, kept_sum / kept, refused, refused_sum / std::max(refused, 1));
  EXPECT_GE(refused, 5);
  EXPECT_LE(refused, kept / 5) << "most fits know their heading";
  EXPECT_GT(refused_sum / refused, 2 * kept_sum / kept) << "the refused are the tail";
}

TEST(TptLocalizer, TwoTiePointsGiveADegradedFitReportedOnlyWhenAsked) {
  TptOptions o;
  o.operator_sim.num_tie_points = 2;
  o.pose.report_degraded = true;
  const TptFactory factory(Data(), o);
  o.pose.report_degraded = false;
  const TptFactory silent(Data(), o);
  double sum_xy = 0, sum_yaw = 0;
  const int runs = 40;
  for (int run = 0; run < runs; ++run) {
    Rng rng = Rng::ForStream(202, run);
    const TiePointSet set = factory.SimulateTiePoints(0, rng, {10.0, 0.0});
    const loc::LocalizerEstimate e = factory.NewRunWithTiePoints(0, set)->Process(Input(0, 5.0, 5.0, 0));
    ASSERT_TRUE(e.estimated) << e.reason;
    EXPECT_TRUE(e.degraded);
    EXPECT_EQ(e.reason, "degraded: 2 tie-points");
    sum_xy += XyError(e.world_from_rover, Truth(0));
    sum_yaw += YawErrorDeg(e.world_from_rover, Truth(0));
    // By default the fit is no answer, and says why.
    const loc::LocalizerEstimate n = silent.NewRunWithTiePoints(0, set)->Process(Input(0, 5.0, 5.0, 0));
    EXPECT_FALSE(n.estimated);
    EXPECT_EQ(n.reason, "degraded: 2 tie-points, not reported");
  }
  std::printf("2 tie-points, 10 px: mean error %.3f m, %.2f deg\n", sum_xy / runs, sum_yaw / runs);
  // Still far better than the 5 m / 5 deg input, but weaker than with 3 (the
  // paper: 1 m, 7.5 deg).
  EXPECT_LT(sum_xy / runs, 1.5);
  // No fit at all when 2 tie-points are not to be used.
  o.pose.degraded_with_two = false;
  const TptFactory strict(Data(), o);
  Rng rng(5);
  const auto e = strict.NewTptRun(0, rng, {10.0, 0.0})->Process(Input(0, 5.0, 5.0, 0));
  EXPECT_FALSE(e.estimated);
  EXPECT_EQ(e.reason, "too few tie-points: 2 < 3");
}

// Features are created where the fix places their landmark's rock well
// enough to tell it from its neighbours (creation.max_gate_m). From a fit of
// 2 tie-points clicked with 30 px errors (a heading several degrees off) far
// landmarks are not paired; without that bound neighbouring rocks are, and
// each then confirms the fix's own error. Counted: the features created, and
// those whose rock, placed by the true pose, lies more than 0.7 m from their
// landmark (rocks every 1.5 m here).
struct Creations {
  int created = 0, wrong = 0;
};

Creations CreateAlongTheDrive(const TptOptions& o) {
  const TptFactory factory(Data(), o);
  Creations c;
  for (int run = 0; run < 40; ++run) {
    Rng rng = Rng::ForStream(404, run);
    const TiePointSet set = factory.SimulateTiePoints(0, rng, {30.0, 0.0});
    auto loc = factory.NewRunWithTiePoints(0, set);
    std::set<long long> seen;
    for (int f = 0; f < Data().frame_count(); ++f) {
      const loc::LocalizerInput in = Input(f, 5.0, 5.0, 0.05);
      loc->Process(in);
      for (const FeatureView& v : loc->features()) {
        if (v.from_operator || v.lost || v.last_frame != f || !seen.insert(v.landmark_id).second) continue;
        const Eigen::Vector2d rock =
            Truth(f) * (in.world_from_rover.Inverse() * Eigen::Vector2d(v.point_in_odometry.head<2>()));
        for (const TiePoint& p : set.points)
          if (p.id == v.landmark_id) { c.wrong += (rock - p.point_in_world).norm() > 0.7; if ((rock - p.point_in_world).norm() > 0.5) std::printf("off %.0f %.1f\n", o.creation.max_gate_m, (rock - p.point_in_world).norm()); }
        ++c.created;
      }
    }
  }
  return c;
}

TEST(TptLocalizer, FeaturesAreCreatedOnlyWhereTheFixTellsTheirRock) {
  TptOptions o;
  o.operator_sim.num_tie_points = 2;
  o.creation.max_gate_m = 0.7;  // tighter than the default, which trades this for longer tracks
  const Creations bounded = CreateAlongTheDrive(o);
  o.creation.max_gate_m = 1e9;
  const Creations unbounded = CreateAlongTheDrive(o);
  std::printf("from 2 tie-points: %d features created, %d on another rock; without the bound %d, %d\n",
              bounded.created, bounded.wrong, unbounded.created, unbounded.wrong);
  EXPECT_GE(bounded.created, 80) << "creation still starts from 2 tie-points";
  EXPECT_LT(bounded.wrong * 100, 8 * bounded.created) << "under 8 % on another rock";
  EXPECT_GT(unbounded.wrong * 100, 15 * unbounded.created) << "the test can tell: over 15 % without the bound";
}

// The input pose is a prior: a fit its covariance cannot hold is refused
// (pose.prior_probability), 2 tie-points too, and one it can hold is the
// fit it was without the gate.
TEST(TptLocalizer, AFitTheInputCannotHoldIsRefused) {
  int refused = 0, kept = 0;
  for (int tie_points : {2, 3}) {
    TptOptions o;
    o.operator_sim.num_tie_points = tie_points;
    o.pose.report_degraded = true;
    const TptFactory gated(Data(), o);
    o.pose.prior_probability = 0;
    const TptFactory ungated(Data(), o);
    for (int run = 0; run < 10; ++run) {
      Rng rng = Rng::ForStream(303, run);
      const TiePointSet set = gated.SimulateTiePoints(0, rng, {10.0, 0.0});
      ASSERT_EQ(set.NumTiePoints(), tie_points);
      // 5 m / 5 deg off, stated as such: held.
      const loc::LocalizerInput loose = Input(0, 5.0, 5.0, 0);
      const loc::LocalizerEstimate free = ungated.NewRunWithTiePoints(0, set)->Process(loose);
      const loc::LocalizerEstimate e = gated.NewRunWithTiePoints(0, set)->Process(loose);
      ASSERT_TRUE(free.estimated) << free.reason;
      ASSERT_TRUE(e.estimated) << e.reason;
      EXPECT_EQ(e.world_from_rover.x, free.world_from_rover.x);
      kept += e.estimated;
      // The same input claiming 0.5 m / 0.5 deg: the fit near the truth is
      // 5 m from it, beyond any quantile of its covariance.
      loc::LocalizerInput tight = loose;
      tight.covariance = Eigen::Vector3d(0.25, 0.25, std::pow(DegToRad(0.5), 2)).asDiagonal();
      const loc::LocalizerEstimate r = gated.NewRunWithTiePoints(0, set)->Process(tight);
      EXPECT_FALSE(r.estimated);
      EXPECT_EQ(r.reason.rfind("inconsistent with the input pose: ", 0), 0u) << r.reason;
      refused += !r.estimated;
      EXPECT_TRUE(ungated.NewRunWithTiePoints(0, set)->Process(tight).estimated);
    }
  }
  EXPECT_EQ(kept, 20);
  EXPECT_EQ(refused, 20);
}

// Where the first image holds no rock to pick (here: none big enough), the
// operator picks salient ground points seen in both images, and TPT starts
// from them.
TEST(TptLocalizer, WithoutRocksGroundPointsGiveTheFirstFix) {
  TptOptions o;
  o.operator_sim.min_diameter_m = 100;
  const TptFactory rocks_only(Data(), o);
  o.operator_sim.max_ground_points = 5;
  const TptFactory factory(Data(), o);
  const int runs = 40;
  int estimates = 0;
  double sum_xy = 0, sum_yaw = 0;
  for (int run = 0; run < runs; ++run) {
    Rng rng = Rng::ForStream(505, run);
    const TiePointSet set = factory.SimulateTiePoints(0, rng, {10.0, 0.0});
    ASSERT_EQ(set.NumTiePoints(), 5);
    for (size_t i = 0; i < set.points.size(); ++i) {
      EXPECT_GE(set.points[i].id, kGroundIdBase);
      for (size_t j = 0; j < i; ++j)
        EXPECT_GE((set.points[i].point_in_world - set.points[j].point_in_world).norm(), 1.5);
    }
    const loc::LocalizerEstimate e = factory.NewRunWithTiePoints(0, set)->Process(Input(0, 5.0, 5.0, 0));
    if (!e.estimated) continue;
    ++estimates;
    sum_xy += XyError(e.world_from_rover, Truth(0));
    sum_yaw += YawErrorDeg(e.world_from_rover, Truth(0));
  }
  std::printf("5 ground points, 10 px: %d estimates of %d, mean error %.3f m, %.2f deg\n", estimates, runs,
              sum_xy / std::max(estimates, 1), sum_yaw / std::max(estimates, 1));
  EXPECT_GE(estimates, runs * 3 / 4);
  EXPECT_LT(sum_xy / estimates, 0.5);
  EXPECT_LT(sum_yaw / estimates, 2.0);
  Rng rng(6);
  const loc::LocalizerEstimate none = rocks_only.NewTptRun(0, rng, {10.0, 0.0})->Process(Input(0, 5.0, 5.0, 0));
  EXPECT_FALSE(none.estimated);
  EXPECT_EQ(none.reason, "too few tie-points: 0 < 3");
}

TEST(TptLocalizer, OneTiePointGivesNoEstimateAndSaysWhy) {
  TptOptions o;
  o.operator_sim.num_tie_points = 1;
  o.creation.enabled = false;
  const TptFactory factory(Data(), o);
  Rng rng(1);
  auto loc = factory.NewTptRun(0, rng, {10.0, 0.0});
  const loc::LocalizerEstimate e = loc->Process(Input(0, 5.0, 5.0, 0));
  EXPECT_FALSE(e.estimated);
  EXPECT_EQ(e.reason, "too few tie-points: 1 < 3");
}

TEST(TptLocalizer, TracksAlongTheDriveAndBeatsDeadReckoning) {
  // 5 % odometry scale error and a 3 m / 3 deg initial error.
  double sum_final = 0, sum_dr = 0;
  int tracked = 0, lost = 0, created = 0, estimates = 0;
  const int runs = 10, last = Data().frame_count() - 1;
  for (int run = 0; run < runs; ++run) {
    Rng rng = Rng::ForStream(303, run);
    auto loc = Factory().NewTptRun(0, rng, {10.0, 0.0});
    loc::LocalizerEstimate e;
    for (int f = 0; f <= last; ++f) {
      e = loc->Process(Input(f, 3.0, 3.0, 0.05));
      estimates += e.estimated && !e.degraded;
    }
    ASSERT_TRUE(e.estimated) << e.reason;
    sum_final += XyError(e.world_from_rover, Truth(last));
    sum_dr += XyError(Input(last, 3.0, 3.0, 0.05).world_from_rover, Truth(last));
    tracked += loc->stats().tracked;
    lost += loc->stats().lost;
    created += loc->stats().created;
  }
  const double track_rate = static_cast<double>(tracked) / (tracked + lost);
  std::printf("along %d frames: final error %.3f m (dead reckoning %.3f m), %d/%d estimates, "
              "track rate %.2f, %.1f features created per run\n",
              last + 1, sum_final / runs, sum_dr / runs, estimates, runs * (last + 1), track_rate,
              static_cast<double>(created) / runs);
  EXPECT_EQ(estimates, runs * (last + 1)) << "an estimate at every acquisition";
  EXPECT_LT(sum_final / runs, 0.3) << "m, the initial-pose target holds along the drive";
  EXPECT_LT(sum_final / runs, 0.2 * sum_dr / runs);
  // Features leave the field of view as the rover drives (it turns them
  // into losses) but most relocations succeed.
  EXPECT_GT(track_rate, 0.8);
  EXPECT_GT(created, 0) << "orbital landmarks entering the view become features";
}

TEST(TptLocalizer, AHandWrittenTiePointFileIsTheOperator) {
  Rng rng(9);
  const TiePointSet set = Factory().SimulateTiePoints(0, rng, {10.0, 1.0});
  const std::string path = alper::testing::FreshDir("tpt") + "/tie_points.csv";
  WriteTiePoints(path, set);
  TptOptions o;
  o.tie_points_file = path;
  const TptFactory from_file(Data(), o);
  Rng unused(1234);  // a file's run draws nothing
  auto a = from_file.NewRun(0, unused);
  auto b = Factory().NewRunWithTiePoints(0, set);
  for (int f = 0; f < Data().frame_count(); ++f) {
    const auto ea = a->Process(Input(f, 2.0, 2.0, 0.03));
    const auto eb = b->Process(Input(f, 2.0, 2.0, 0.03));
    ASSERT_EQ(ea.estimated, eb.estimated);
    EXPECT_EQ(ea.world_from_rover.x, eb.world_from_rover.x) << "frame " << f;
    EXPECT_EQ(ea.world_from_rover.y, eb.world_from_rover.y);
    EXPECT_EQ(ea.world_from_rover.yaw, eb.world_from_rover.yaw);
  }
  // A file made for another frame cannot start a run there.
  auto late = from_file.NewRun(2, unused);
  const auto e = late->Process(Input(2, 2.0, 2.0, 0.03));
  EXPECT_FALSE(e.estimated);
  EXPECT_EQ(e.reason, "the tie-points are of frame 0, the run starts at frame 2");
  // A missing file is an error naming it.
  o.tie_points_file = path + ".missing";
  EXPECT_THROW(TptFactory(Data(), o), Error);
  // A click without a positive σ has no closeness prior.
  TiePointSet zero = set;
  for (TiePoint& p : zero.points)
    if (p.has_feature) p.sigma_px = 0;
  EXPECT_THROW(Factory().NewRunWithTiePoints(0, zero), Error);
}

TEST(TptLocalizer, RunsAreDeterministic) {
  auto run = [](uint64_t seed) {
    Rng rng(seed);
    auto loc = Factory().NewRun(0, rng);
    std::vector<double> out;
    for (int f = 0; f < Data().frame_count(); ++f) {
      const auto e = loc->Process(Input(f, 4.0, 4.0, 0.04));
      out.insert(out.end(), {e.world_from_rover.x, e.world_from_rover.y, e.world_from_rover.yaw,
                             e.covariance(0, 0), static_cast<double>(e.inliers)});
    }
    return out;
  };
  EXPECT_EQ(run(77), run(77));
  EXPECT_NE(run(77), run(78)) << "the operator's noise comes from the run's stream";
}

}  // namespace
}  // namespace alper::tpt
