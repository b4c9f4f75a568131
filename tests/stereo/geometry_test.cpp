// Cloud, DEM and orthoimage geometry on exact synthetic pairs (ray-cast
// terrain with known height and albedo): frames L, R and W, σZ range bound.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <vector>

#include <gtest/gtest.h>

#include "alper/stereo/cloud.h"
#include "alper/stereo/disparity.h"
#include "alper/stereo/evaluate.h"
#include "alper/stereo/products.h"
#include "alper/testing/stereo/synthetic.h"

namespace alper::stereo {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

struct Scene {
  SyntheticTerrain terrain;
  CameraModel camera = SyntheticCamera(320, 256);
  Pose3 rover_from_camera = SyntheticRoverFromCamera(0, -25);
  Pose3 world_from_rover;
  SyntheticPair pair;
  cv::Mat1f disparity;
  StereoOptions options;
};

Scene MakeScene(double roll_deg, double pitch_deg, double yaw_deg, double x, double y) {
  Scene s;
  s.world_from_rover =
      Pose3(QuaternionFromRpy(DegToRad(roll_deg), DegToRad(pitch_deg), DegToRad(yaw_deg)),
            Eigen::Vector3d(x, y, s.terrain.Height(x, y)));
  s.pair = RenderSyntheticPair(s.terrain, s.camera, s.world_from_rover * s.rover_from_camera);
  s.disparity = ComputeDisparity(s.pair.left, s.pair.right, s.options.disparity,
                                 s.options.disparity.NumDisparities(s.camera.fx, s.camera.baseline_m));
  return s;
}

TEST(Synthetic, DisparityMatchesTheRayCastDepth) {
  const Scene s = MakeScene(0, 0, 0, 0, 0);
  const DisparityScore sc = ScoreDisparity(s.disparity, DisparityFromDepth(s.pair.depth, s.camera));
  std::printf("synthetic 320x256: density %.3f, bad-1px returned %.4f, bad-2px all %.4f\n",
              sc.density, sc.bad1_returned, sc.bad2_all);
  // Exact rectified views of a well-textured surface: nearly every ground
  // pixel is matched to within 1 px; measured density 0.95, bad-1px 0.02.
  EXPECT_GT(sc.density, 0.85);
  EXPECT_LT(sc.bad1_returned, 0.05);
}

TEST(Synthetic, CloudStaysWithinTheDepthSigmaBound) {
  const Scene s = MakeScene(0, 0, 0, 0, 0);
  const PointCloud cam = DisparityToCloud(s.disparity, s.camera, Pose3(), s.options.cloud);
  const double z_max = s.options.cloud.MaxDepth(s.camera.fx, s.camera.baseline_m);
  ASSERT_GT(cam.points.size(), 10000u);
  float deepest = 0;
  for (const auto& p : cam.points) deepest = std::max(deepest, p.z());
  EXPECT_LE(deepest, z_max * (1 + 1e-6));
  // The far end is used: the bench sees ground beyond the bound.
  EXPECT_GT(deepest, 0.9 * z_max);
  for (const auto& p : cam.points)
    ASSERT_LE(DepthSigma(p.z(), s.options.cloud.sigma_disparity_px, s.camera),
              s.options.cloud.max_depth_sigma_m * (1 + 1e-5));
}

TEST(Synthetic, DepthErrorFollowsTheSigmaModel) {
  const Scene s = MakeScene(0, 0, 0, 0, 0);
  const auto bins = DepthErrorByRange(s.disparity, s.pair.depth, s.camera,
                                      s.options.cloud.sigma_disparity_px, {2, 4, 6, 8});
  for (const RangeBin& b : bins) {
    std::printf("Z %.0f-%.0f m: %ld px, RMS dZ %.4f m, model %.4f m, RMS dd %.3f px\n", b.lo_m,
                b.hi_m, b.returned, b.rms_error_m, b.model_sigma_m, b.rms_disparity_px);
    ASSERT_GT(b.returned, 500);
    // The σd of the model (0.25 px) bounds the measured disparity noise and
    // the depth error grows with Z² as the model says (within a factor 2).
    EXPECT_LT(b.rms_disparity_px, 0.25) << b.lo_m;
    EXPECT_LT(b.rms_error_m, 1.0 * b.model_sigma_m) << b.lo_m;
    EXPECT_GT(b.rms_error_m, 0.1 * b.model_sigma_m) << b.lo_m;
  }
  EXPECT_GT(bins[2].rms_error_m, 2.5 * bins[0].rms_error_m);  // (7/3)² = 5.4 in theory
}

// Heights of the DEM against the analytic surface at the cell centres.
std::vector<double> HeightErrors(const LocalDem& dem, const SyntheticTerrain& t,
                                 const std::function<Eigen::Vector3d(double, double, double)>& to_world,
                                 int min_count) {
  std::vector<double> e;
  for (int r = 0; r < dem.georef.height; ++r)
    for (int c = 0; c < dem.georef.width; ++c) {
      if (!(dem.count(r, c) >= min_count)) continue;
      const Eigen::Vector2d xy = dem.georef.PixelToWorld(c, r);
      const Eigen::Vector3d w = to_world(xy.x(), xy.y(), dem.mean(r, c));
      e.push_back(std::abs(w.z() - t.Height(w.x(), w.y())));
    }
  return e;
}

TEST(Synthetic, LevelFrameDemMatchesTheSurfaceUnderRollAndPitch) {
  // A tilted rover: 6° roll, -4° pitch, heading 35°, off the origin.
  const Scene s = MakeScene(6, -4, 35, 3.0, -2.0);
  const Pose3 level_from_rover = LevelFromRover(s.world_from_rover);
  const Pose3 level_from_camera = level_from_rover * s.rover_from_camera;
  const Eigen::Vector2d center =
      GridCenter(level_from_camera, level_from_rover, s.options.dem.center_distance_m);
  const GroundProducts g = ComputeGround(s.disparity, s.pair.left, s.camera, level_from_camera,
                                         center, "L", s.options);
  EXPECT_EQ(g.dem.georef.width, 240);   // 12 m / 5 cm
  EXPECT_EQ(g.dem_orbital.georef.width, 48);  // 12 m / 0.25 m
  EXPECT_EQ(g.dem.georef.x0, g.dem_orbital.georef.x0);  // the grids nest
  EXPECT_EQ(g.dem.georef.y0, g.dem_orbital.georef.y0);
  // p_W.xy = world_from_level(x, y, yaw) · p_L.xy, p_W.z = p_L.z + z_rover.
  const Pose2 wl = s.world_from_rover.ToPose2();
  auto to_world = [&](double x, double y, double z) {
    const Eigen::Vector2d p = wl * Eigen::Vector2d(x, y);
    return Eigen::Vector3d(p.x(), p.y(), z + s.world_from_rover.translation.z());
  };
  const auto e = HeightErrors(g.dem, s.terrain, to_world, 3);
  std::printf("L DEM: %zu cells with >= 3 points, median |dh| %.4f m\n", e.size(), Median(e));
  ASSERT_GT(e.size(), 3000u);
  // Cells of >= 3 points within 9.4 m: height error well under σZ (which is
  // mostly along the line of sight, at 10-30° from the horizontal).
  EXPECT_LT(Median(e), 0.015);
  // The same without removing roll and pitch would be off by sin(6°) · 3 m.
  const auto e_coarse = HeightErrors(g.dem_orbital, s.terrain, to_world, 10);
  std::printf("L DEM 0.25 m: %zu cells, median |dh| %.4f m\n", e_coarse.size(), Median(e_coarse));
  EXPECT_LT(Median(e_coarse), 0.03);  // a 25 cm cell's mean vs its centre
}

TEST(Synthetic, LevelFrameIgnoresYawAndPosition) {
  const Pose3 a(QuaternionFromRpy(0.1, -0.05, 0.3), Eigen::Vector3d(1, 2, 3));
  const Pose3 b(QuaternionFromRpy(0.1, -0.05, -2.0), Eigen::Vector3d(-5, 7, 0));
  EXPECT_LT((LevelFromRover(a).Matrix() - LevelFromRover(b).Matrix()).norm(), 1e-12);
  EXPECT_LT(LevelFromRover(a).translation.norm(), 1e-15);
  // L keeps world z up: level_from_world is a pure rotation about z.
  const Eigen::Matrix3d lw =
      (LevelFromRover(a) * a.Inverse()).rotation.toRotationMatrix();
  EXPECT_NEAR(lw(2, 2), 1.0, 1e-12);
  // ... and x along the heading: the rover x axis has no L y component.
  const Eigen::Vector3d x_in_l = LevelFromRover(a).rotation * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(x_in_l.y(), 0.0, 1e-12);
  EXPECT_GT(x_in_l.x(), 0.99);
}

TEST(Synthetic, WorldFrameDemAndOrthoMatchTheTerrain) {
  const Scene s = MakeScene(3, 2, -60, -4.0, 5.0);
  const Pose3 world_from_camera = s.world_from_rover * s.rover_from_camera;
  const Eigen::Vector2d center =
      GridCenter(world_from_camera, s.world_from_rover, s.options.dem.center_distance_m);
  const GroundProducts g = ComputeGround(s.disparity, s.pair.left, s.camera, world_from_camera,
                                         center, "W", s.options);
  // W grids are aligned with the orbital pixels (corner on multiples of 0.25 m).
  EXPECT_NEAR(std::remainder(g.dem.georef.x0, 0.25), 0.0, 1e-9);
  EXPECT_NEAR(std::remainder(g.dem.georef.y0, 0.25), 0.0, 1e-9);
  auto identity = [](double x, double y, double z) { return Eigen::Vector3d(x, y, z); };
  const auto e = HeightErrors(g.dem, s.terrain, identity, 3);
  std::printf("W DEM: %zu cells with >= 3 points, median |dh| %.4f m\n", e.size(), Median(e));
  ASSERT_GT(e.size(), 3000u);
  EXPECT_LT(Median(e), 0.015);
  // The orthoimage carries the terrain's albedo: grey levels agree with the
  // albedo at the cell centre (the texture has 4 cm detail, so per-cell
  // differences of several levels are expected; the median is small).
  std::vector<double> de;
  for (int r = 0; r < g.ortho.georef.height; ++r)
    for (int c = 0; c < g.ortho.georef.width; ++c) {
      if (!g.ortho.valid(r, c) || !(g.dem.count(r, c) >= 3)) continue;
      const Eigen::Vector2d p = g.ortho.georef.PixelToWorld(c, r);
      de.push_back(std::abs(g.ortho.intensity(r, c) - s.terrain.Albedo(p.x(), p.y())));
    }
  std::printf("W ortho: %zu cells, median |grey - albedo| %.2f; orbital %d of %d DEM cells\n",
              de.size(), Median(de), g.ortho_orbital.ValidCells(), g.dem_orbital.ValidCells());
  ASSERT_GT(de.size(), 3000u);
  EXPECT_LT(Median(de), 12.0);  // of a 30..225 range (random would give ~45)
  // The orbital ortho is valid over most of its in-range footprint.
  EXPECT_GT(g.ortho_orbital.ValidCells(), 0.5 * g.dem_orbital.ValidCells());
}

TEST(Synthetic, HoleFillingFillsOnlySmallEnclosedHoles) {
  LocalDem dem;
  dem.georef = {0, 10, 0.5, 20, 20};
  dem.mean = cv::Mat1f(20, 20);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 20; ++c) dem.mean(r, c) = 0.1f * c;  // a plane
  dem.filled = cv::Mat1b(20, 20, uchar(0));
  dem.mean(5, 5) = NAN;                                  // 1-cell hole
  dem.mean(10, 10) = dem.mean(10, 11) = dem.mean(11, 10) = dem.mean(11, 11) = NAN;  // 4 cells
  for (int r = 2; r < 8; ++r)
    for (int c = 12; c < 18; ++c) dem.mean(r, c) = NAN;  // 36 cells: too big
  dem.mean(0, 3) = NAN;                                  // touches the border
  EXPECT_EQ(FillSmallHoles(&dem, 9), 5);
  EXPECT_NEAR(dem.mean(5, 5), 0.5f, 1e-4);   // harmonic fill reproduces a plane
  EXPECT_NEAR(dem.mean(10, 11), 1.1f, 1e-3);
  EXPECT_TRUE(std::isnan(dem.mean(4, 14)));
  EXPECT_TRUE(std::isnan(dem.mean(0, 3)));
  EXPECT_EQ(dem.filled(5, 5), 1);
  EXPECT_EQ(dem.filled(4, 14), 0);
}

}  // namespace
}  // namespace alper::stereo
