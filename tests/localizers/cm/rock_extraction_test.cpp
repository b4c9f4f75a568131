#include "alper/localizers/cm/rock_extraction.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "alper/testing/cm/synthetic_scene.h"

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
  EXPECT_LT(std::sqrt(err2 / std::max(1, true_pos)), 0.10);  // 0.077 m (0.119 m with the mask a pixel off)
}

// The opened mask lies on the heights it was cut from: every rock pixel is
// above the height threshold (an opening keeps part of the first mask), and
// a square rock's blob is centred on it. OpenCV's opening with an even
// kernel shifted the mask a pixel up and left: the rim it left behind was
// ground, and the blob's centre a pixel off.
TEST(RockExtraction, TheOpenedMaskLiesOnTheHeights) {
  Raster dem(Georef{0.5, 6, 0.05, 120, 120}, 0.0f);
  const int r0 = 40, c0 = 50, side = 8;  // a 0.4 m square block, 0.25 m high
  for (int r = r0; r < r0 + side; ++r)
    for (int c = c0; c < c0 + side; ++c) dem.data(r, c) = 0.25f;
  RockExtractionOptions o;
  o.sensor_in_level = {0, 3};
  o.ground_window_m = 0;
  RockExtractionDebug dbg;
  RockExtractionReport rep;
  const auto cands = ExtractRocks(dem, o, &rep, &dbg);
  int rock_px = 0, below = 0;
  for (int r = 0; r < dbg.mask.rows; ++r)
    for (int c = 0; c < dbg.mask.cols; ++c) {
      if (!dbg.mask(r, c)) continue;
      ++rock_px;
      below += !(dbg.height_above_ground(r, c) >= o.height_threshold_m);
    }
  EXPECT_EQ(rock_px, side * side);
  EXPECT_EQ(below, 0);
  ASSERT_EQ(cands.size(), 1u);
  const Eigen::Vector2d centre(0.5 + (c0 + side / 2.0) * 0.05, 6 - (r0 + side / 2.0) * 0.05);
  EXPECT_LT((cands[0].point_in_level - centre).norm(), 0.005);
}

// A DEM of hills like the second shortest octave of the hilly scenes
// (7.5 m wavelength, crossed sines of 0.8 m amplitude: 0.56 /m of curvature
// along each axis at a crest), 5 mm of noise, and optionally six rocks of
// 0.4-0.7 m, 0.15-0.3 m high. (On the shortest octave, 3.75 m, the quadratic
// does not help: 0.25 m crossed sines leave 0.15 m of misfit, the planes
// 0.11 m; docs/cm.md.)
struct Dome {
  double x, y, diameter, height;
};
const std::vector<Dome> kHillRocks = {{2.5, 1.0, 0.5, 0.2},  {3.8, -1.6, 0.6, 0.25}, {5.0, 0.6, 0.4, 0.15},
                                      {6.1, -0.4, 0.7, 0.3}, {4.4, 2.4, 0.5, 0.2},  {7.0, 1.8, 0.6, 0.25}};
Raster HillDem(const std::vector<Dome>& rocks) {
  const double k = 2 * M_PI / 7.5;
  Raster dem(Georef{0.5, 6, 0.05, 240, 240}, 0.0f);
  Rng rng(11);
  for (int r = 0; r < dem.data.rows; ++r)
    for (int c = 0; c < dem.data.cols; ++c) {
      const double x = 0.5 + (c + 0.5) * 0.05, y = 6 - (r + 0.5) * 0.05;
      double z = 0.8 * std::sin(k * x + 1) * std::cos(k * y + 0.5) + rng.Normal(0, 0.005);
      for (const Dome& d : rocks) {
        const double u = std::hypot(x - d.x, y - d.y) / (0.5 * d.diameter);
        if (u < 1) z += d.height * std::sqrt(1 - u * u);
      }
      dem.data(r, c) = static_cast<float>(z);
    }
  return dem;
}

// 95th percentile of |height above ground| over the DEM's interior (a cell
// from the edges), without the local ground refinement: the misfit of the
// cell surfaces alone.
double GroundMisfit95(const RockExtractionOptions& options) {
  RockExtractionOptions o = options;
  o.ground_window_m = 0;
  RockExtractionDebug dbg;
  ExtractRocks(HillDem({}), o, nullptr, &dbg);
  std::vector<float> h;
  for (int r = 30; r < 210; ++r)
    for (int c = 30; c < 210; ++c) h.push_back(std::abs(dbg.height_above_ground(r, c)));
  std::nth_element(h.begin(), h.begin() + h.size() * 95 / 100, h.end());
  return h[h.size() * 95 / 100];
}

// On hills curved on the scale of a few cells the planes leave their
// curvature (0.56 /m over a half cell of 0.75 m: 0.16 m), the quadratics
// much less; with the quadratic ground every rock is found and no blob is
// kept elsewhere (the planes keep one, at the DEM's edge).
TEST(RockExtraction, QuadraticGroundFollowsHillsThatPlanesCut) {
  RockExtractionOptions ro;
  const double planes_misfit = GroundMisfit95(ro);
  ro.ground_model = GroundModel::kQuadratic;
  const double quadratic_misfit = GroundMisfit95(ro);
  EXPECT_GT(planes_misfit, 0.12);    // measured 0.16
  EXPECT_LT(quadratic_misfit, 0.08);  // measured 0.05: the quartic terms over 3 m windows, and the noise

  const auto cands = ExtractRocks(HillDem(kHillRocks), ro);
  std::vector<bool> hit(kHillRocks.size(), false);
  int false_blobs = 0;
  for (const auto& c : cands) {
    bool on_rock = false;
    for (size_t i = 0; i < kHillRocks.size(); ++i)
      if ((c.point_in_level - Eigen::Vector2d(kHillRocks[i].x, kHillRocks[i].y)).norm() < 0.3) on_rock = hit[i] = true;
    false_blobs += !on_rock;
  }
  EXPECT_EQ(std::count(hit.begin(), hit.end(), true), 6);
  EXPECT_EQ(false_blobs, 0);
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
  ro.ground_model = GroundModel::kQuadratic;
  EXPECT_TRUE(ExtractRocks(nan_dem, ro, &rep).empty());
  EXPECT_EQ(rep.message, "no valid DEM pixel");
  EXPECT_TRUE(ExtractRocks(flat, ro, &rep).empty());
  // A strip four pixels wide (a DEM edge): the quadratic terms are barely
  // constrained across it; no crash, no candidate on a plain slope.
  Raster strip(Georef{0.5, 6, 0.05, 240, 240}, std::numeric_limits<float>::quiet_NaN());
  for (int r = 118; r < 122; ++r)
    for (int c = 0; c < 240; ++c) strip.data(r, c) = 0.01f * c;
  EXPECT_TRUE(ExtractRocks(strip, ro, &rep).empty());
}

}  // namespace
}  // namespace alper::cm
