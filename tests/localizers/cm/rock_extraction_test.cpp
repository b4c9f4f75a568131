#include "localizers/cm/rock_extraction.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "localizers/cm/synthetic_scene.h"

namespace alper::cm {
namespace {

// Rock extraction on the synthetic DEMs of a paper-like rock field (one
// 0.2-1 m rock per 16 m^2, gravel below 20 cm, range-dependent stereo noise):
// every third frame of a 40 m traverse, candidates compared with the rocks of
// the scene. The CM landmark class (>= 0.3 m) in 2-8 m range is found, few
// candidates are gravel or nothing, and the found ones are placed to about
// a DEM cell or two.
TEST(RockExtraction, FindsTheLandmarkClassOnSyntheticDems) {
  synthetic::SceneOptions so;
  so.trajectory.length_m = 40;
  so.seed = 3;
  so.rocks.paper_like = true;
  const auto scene = synthetic::MakeScene(so);
  synthetic::DemOptions dopt;
  RockExtractionOptions ro;
  ro.sensor_in_level = {dopt.mast_x_m, 0};
  Rng rng(5);
  int seen = 0, found = 0, true_pos = 0, false_pos = 0, frames = 0;
  double err2 = 0;
  for (size_t f = 0; f < scene.poses.size(); f += 3) {
    ++frames;
    const Raster dem = synthetic::RenderDem(scene, scene.poses[f], dopt, rng);
    RockExtractionReport rep;
    const auto cands = ExtractRocks(dem, ro, &rep);
    const Pose2 world_from_level = scene.poses[f].ToPose2();
    const Pose2 level_from_world = world_from_level.Inverse();
    for (const auto& b : scene.bumps) {
      if (b.kind == 0 || b.diameter_m < 0.3) continue;  // gravel, or below the landmark class
      const Eigen::Vector2d l = level_from_world * Eigen::Vector2d(b.x, b.y);
      const double range = (l - ro.sensor_in_level).norm();
      if (range < 2 || range >= 8 || std::abs(std::atan2(l.y(), l.x() - ro.sensor_in_level.x())) > DegToRad(26))
        continue;
      ++seen;
      for (const auto& c : cands)
        if ((c.point_in_level - l).norm() < 0.3) {
          ++found;
          break;
        }
    }
    for (const auto& c : cands) {
      const Eigen::Vector2d w = world_from_level * c.point_in_level;
      double best = std::numeric_limits<double>::infinity();
      int kind = -1;
      for (int k : scene.BumpsNear(w.x(), w.y(), 2.0)) {
        const auto& b = scene.bumps[k];
        const double d = std::hypot(b.x - w.x(), b.y - w.y());
        if (d < best) best = d, kind = b.kind;
      }
      if (best < 0.3 && kind >= 1) {
        ++true_pos;
        err2 += best * best;
      } else {
        ++false_pos;
      }
    }
  }
  ASSERT_GT(seen, 30);  // the scene shows the class often enough to measure
  EXPECT_GE(found, 0.9 * seen) << found << " of " << seen;
  EXPECT_LT(false_pos / static_cast<double>(frames), 1.0);
  EXPECT_GT(true_pos / static_cast<double>(frames), 1.5);
  EXPECT_LT(std::sqrt(err2 / std::max(1, true_pos)), 0.15);
}

// A DEM without data, or a flat one: no candidate, with the reason.
TEST(RockExtraction, EmptyAndFlatDems) {
  RockExtractionOptions ro;
  RockExtractionReport rep;
  Raster nan_dem(Georef{0.5, 6, 0.05, 240, 240}, std::numeric_limits<float>::quiet_NaN());
  EXPECT_TRUE(ExtractRocks(nan_dem, ro, &rep).empty());
  EXPECT_EQ(rep.message, "no valid DEM pixel");
  Raster flat(Georef{0.5, 6, 0.05, 240, 240}, 0.0f);
  EXPECT_TRUE(ExtractRocks(flat, ro, &rep).empty());
}

}  // namespace
}  // namespace alper::cm
