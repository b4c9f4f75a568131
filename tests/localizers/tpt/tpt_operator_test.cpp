// The simulated operator of the ground segment, on the rendered fixture.
#include "alper/localizers/tpt/operator.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "alper/tests/core/test_dataset.h"
#include "alper/tests/localizers/tpt/tpt_test_data.h"

namespace alper::tpt {
namespace {

const Dataset& Data() { return testing::SmallDataset(); }

TEST(TptOperator, CandidatesAreVisibleUnoccludedAndInRange) {
  const OperatorOptions o;
  const OperatorCandidates c = FindOperatorCandidates(Data(), 0, o);
  // The scene is made for TPT: enough rocks for 5 tie-points in the first image.
  ASSERT_GE(c.tie_candidates.size(), 5u);
  const cv::Mat1f depth = Data().LoadDepth(0);
  const CameraModel& cam = Data().calib().camera;
  const Pose3 wc = Data().WorldFromCamera(0, Data().poses()[0].world_from_rover);
  for (const VisibleRock& v : c.tie_candidates) {
    EXPECT_GE(v.rock.diameter_m, o.min_diameter_m);
    EXPECT_GE(v.range_m, o.min_range_m);
    EXPECT_LE(v.range_m, o.max_range_m);
    EXPECT_GE(v.size_px, o.min_size_px);
    EXPECT_TRUE(v.pixel.x() >= o.image_margin_px && v.pixel.x() <= cam.width - 1 - o.image_margin_px);
    // What the camera sees at the pixel is the rock: the rendered depth is
    // between its front (centre depth - 0.6 diameter - tolerance) and its centre.
    const Eigen::Vector3d p = wc.Inverse() * Eigen::Vector3d(v.rock.x, v.rock.y, v.rock.z + 0.5 * v.rock.height_m);
    const float seen = depth(static_cast<int>(std::lround(v.pixel.y())), static_cast<int>(std::lround(v.pixel.x())));
    EXPECT_LE(seen, p.z() + o.occlusion_tolerance_m) << "rock " << v.rock.id;
    EXPECT_GE(seen, p.z() - 0.6 * v.rock.diameter_m - o.occlusion_tolerance_m) << "rock " << v.rock.id;
  }
  // Occlusion test is not vacuous: some rocks of the catalogue in the image are rejected.
  int in_image = 0;
  for (const Rock& r : Data().rocks()) {
    const Eigen::Vector3d p = wc.Inverse() * Eigen::Vector3d(r.x, r.y, r.z + 0.5 * r.height_m);
    const Eigen::Vector2d px = cam.Project(p);
    in_image += p.z() > 0 && px.x() >= 0 && px.x() < cam.width && px.y() >= 0 && px.y() < cam.height;
  }
  EXPECT_GT(in_image, static_cast<int>(c.tie_candidates.size()));
}

TEST(TptOperator, ClickNoiseHasTheConfiguredSigma) {
  OperatorOptions o;
  o.num_tie_points = 5;
  const OperatorCandidates c = FindOperatorCandidates(Data(), 0, o);
  const double res = Data().ortho_info().georef.resolution_m;
  const OperatorNoise noise{10.0, 2.0};
  double sum2_px = 0, sum2_m = 0;
  int n_px = 0, n_m = 0;
  for (uint64_t run = 0; run < 80; ++run) {
    Rng rng = Rng::ForStream(17, run);
    const TiePointSet set = SimulateOperator(c, res, o, noise, rng);
    EXPECT_EQ(set.NumTiePoints(), 5);
    for (const TiePoint& p : set.points) {
      const Rock* rock = nullptr;
      for (const Rock& r : Data().rocks())
        if (r.id == p.id) rock = &r;
      ASSERT_NE(rock, nullptr);
      sum2_m += (p.point_in_world - Eigen::Vector2d(rock->x, rock->y)).squaredNorm();
      n_m += 2;
      EXPECT_NEAR(p.sigma_m, 2.0 * res, 1e-12);
      if (!p.has_feature) continue;
      for (const VisibleRock& v : c.tie_candidates)
        if (v.rock.id == p.id) sum2_px += (p.pixel - v.pixel).squaredNorm();
      n_px += 2;
      EXPECT_EQ(p.sigma_px, 10.0);
      EXPECT_EQ(p.frame, 0);
    }
  }
  // 800 draws per axis: the RMS is within 10 % of σ with a margin of > 4
  // standard errors (σ / sqrt(2 n) = 2.5 %).
  EXPECT_NEAR(std::sqrt(sum2_px / n_px), 10.0, 1.0) << "px";
  EXPECT_NEAR(std::sqrt(sum2_m / n_m), 2.0 * res, 0.1 * 2.0 * res) << "m";
}

TEST(TptOperator, PicksSpreadTiePointsAndListsTheOthersAsOrbitalLandmarks) {
  OperatorOptions o;
  o.num_tie_points = 4;
  const OperatorCandidates c = FindOperatorCandidates(Data(), 0, o);
  Rng rng(3);
  const TiePointSet set = SimulateOperator(c, 0.25, o, {0, 0}, rng);
  std::set<long long> ids, ties;
  for (const TiePoint& p : set.points) {
    EXPECT_TRUE(ids.insert(p.id).second) << "duplicate " << p.id;
    if (p.has_feature) ties.insert(p.id);
  }
  EXPECT_EQ(ties.size(), 4u);
  EXPECT_EQ(set.NumOrbitalOnly(), static_cast<int>(c.tie_candidates.size() - 4 + c.orbital_candidates.size()));
  // Farthest-point picking: the tie-points are further apart than the
  // nearest neighbours among all candidates.
  double min_tie = 1e9, min_all = 1e9;
  for (size_t i = 0; i < c.tie_candidates.size(); ++i)
    for (size_t j = i + 1; j < c.tie_candidates.size(); ++j) {
      const Rock &a = c.tie_candidates[i].rock, &b = c.tie_candidates[j].rock;
      const double d = std::hypot(a.x - b.x, a.y - b.y);
      min_all = std::min(min_all, d);
      if (ties.count(a.id) && ties.count(b.id)) min_tie = std::min(min_tie, d);
    }
  EXPECT_GT(min_tie, min_all);
  // Written and read back as the hand-written format.
  const std::string path = alper::testing::FreshDir("op") + "/tie_points.csv";
  WriteTiePoints(path, set);
  const TiePointSet back = ReadTiePoints(path);
  ASSERT_EQ(back.points.size(), set.points.size());
  for (size_t i = 0; i < set.points.size(); ++i) {
    EXPECT_EQ(back.points[i].id, set.points[i].id);
    EXPECT_EQ(back.points[i].point_in_world, set.points[i].point_in_world);
    EXPECT_EQ(back.points[i].pixel, set.points[i].pixel);
  }
}

}  // namespace
}  // namespace alper::tpt
