// Dataset frames through the whole pipeline and the on-disk cache, on a
// synthetic dataset written with core's dataset writer.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "alper/core/dataset.h"
#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/stereo/evaluate.h"
#include "alper/stereo/products.h"
#include "alper/tests/core/test_dataset.h"
#include "alper/tests/stereo/synthetic_dataset.h"

namespace alper::stereo {
namespace {
namespace fs = std::filesystem;

// Three frames along a short drive, with roll and pitch.
std::string WriteSyntheticDataset(const std::string& name) {
  testing::SyntheticDatasetSpec spec;
  spec.world_from_rover = {testing::OnGround(spec.terrain, 0.0, 0.0, 2, -3, 20),
                           testing::OnGround(spec.terrain, 0.5, 0.2, -4, 1, 22),
                           testing::OnGround(spec.terrain, 1.0, 0.4, 1, 5, 24)};
  const std::string dir = testing::FreshDir(name);
  WriteDataset(dir, testing::SyntheticDatasetContent(spec));
  return dir;
}

bool SameNaN(const cv::Mat1f& a, const cv::Mat1f& b) {
  if (a.size() != b.size()) return false;
  for (int r = 0; r < a.rows; ++r)
    for (int c = 0; c < a.cols; ++c) {
      const float x = a(r, c), y = b(r, c);
      if (!(x == y || (std::isnan(x) && std::isnan(y)))) return false;
    }
  return true;
}

TEST(Pipeline, FrameProductsAreInTheLevelFrameAndCached) {
  const Dataset d = Dataset::Open(WriteSyntheticDataset("ds"));
  const StereoOptions options;
  ASSERT_FALSE(IsCached(d, options, 1));
  const FrameProducts p = LoadOrCompute(d, 1, options);
  EXPECT_FALSE(p.from_cache);
  EXPECT_TRUE(IsCached(d, options, 1));
  EXPECT_EQ(p.level.frame, "L");
  EXPECT_EQ(p.level.dem.frame, "L");
  EXPECT_EQ(p.level.ortho_orbital.georef.resolution_m, 0.25);
  EXPECT_EQ(p.level.dem.georef.resolution_m, 0.05);
  // The disparity is scored against the dataset's true depth.
  const DisparityScore s =
      ScoreDisparity(p.disparity, DisparityFromDepth(d.LoadDepth(1), d.calib().camera));
  EXPECT_GT(s.density, 0.85);
  EXPECT_LT(s.bad2_returned, 0.02);
  // L DEM against the DEM of the true depth in L (same grid): cm-level.
  const LocalDem truth = TruthDem(d.LoadDepth(1), p.camera, p.level.frame_from_camera,
                                  p.level.dem.georef, "L", options.cloud, 1);
  const DemScore ds = ScoreDem(p.level.dem, truth);
  std::printf("synthetic dataset frame 1: coverage %.3f, median |dh| %.4f m, p95 %.4f m, "
              "flat RMSE %.4f m (%d cells)\n",
              ds.coverage, ds.median_abs_dh_m, ds.p95_abs_dh_m, ds.rmse_flat_m, ds.flat_cells);
  // Measured: coverage 0.76 (far cells hold one or two pixels of the true
  // depth; an invalid disparity there empties the cell), median |dh| 8 mm,
  // near-flat RMSE 4 cm (the far cells: σZ 0.2 m along rays 10-15° below
  // the horizontal).
  EXPECT_GT(ds.coverage, 0.70);
  EXPECT_LT(ds.median_abs_dh_m, 0.015);
  EXPECT_LT(ds.rmse_flat_m, 0.06);

  // Second call: read back, identical products.
  const FrameProducts q = LoadOrCompute(d, 1, options);
  EXPECT_TRUE(q.from_cache);
  EXPECT_TRUE(SameNaN(p.disparity, q.disparity));
  EXPECT_TRUE(SameNaN(p.level.dem.mean, q.level.dem.mean));
  EXPECT_TRUE(SameNaN(p.level.dem.spread, q.level.dem.spread));
  EXPECT_TRUE(SameNaN(p.level.ortho.intensity, q.level.ortho.intensity));
  EXPECT_TRUE(SameNaN(p.level.ortho_orbital.intensity, q.level.ortho_orbital.intensity));
  EXPECT_EQ(p.level.dem.georef, q.level.dem.georef);
  EXPECT_EQ(p.level.cloud.points.size(), q.level.cloud.points.size());
  EXPECT_EQ(cv::countNonZero(p.level.ortho.valid != q.level.ortho.valid), 0);
  // The cache folder holds the products and their georef sidecars.
  const fs::path dir = FrameCacheDir(d, options, 1);
  for (const char* f : {"disparity.exr", "dem_L.exr", "dem_L.json", "dem_L_orbital.exr",
                        "ortho_L.exr", "ortho_L_orbital.json", "meta.json"})
    EXPECT_TRUE(fs::is_regular_file(dir / f)) << f;
  EXPECT_EQ(dir.parent_path().filename().string(), options.Key() + "-" + d.InputsKey());
  EXPECT_TRUE(fs::is_regular_file(dir.parent_path() / "options.json"));
}

TEST(Pipeline, AChangeOfParametersNeverReusesProducts) {
  const Dataset d = Dataset::Open(WriteSyntheticDataset("ds"));
  StereoOptions a;
  LoadOrCompute(d, 0, a);
  StereoOptions b = a;
  b.dem.cell_m = 0.125;
  EXPECT_NE(CacheDir(d, a), CacheDir(d, b));
  EXPECT_FALSE(IsCached(d, b, 0));
  const FrameProducts pb = LoadOrCompute(d, 0, b);
  EXPECT_FALSE(pb.from_cache);
  EXPECT_EQ(pb.level.dem.georef.resolution_m, 0.125);
}

// Products computed from other images are never read for these: a frame's
// images replaced (by black ones, the manifest rehashed) make every cached
// frame a miss, and the products are those of the new images.
TEST(Pipeline, AChangeOfInputsNeverReusesProducts) {
  const std::string dir = WriteSyntheticDataset("ds");
  const StereoOptions options;
  const Dataset before = Dataset::Open(dir);
  const FrameProducts p = LoadOrCompute(before, 0, options);
  ASSERT_TRUE(IsCached(before, options, 0));
  const cv::Mat1b black(before.LoadLeft(0).size(), uint8_t{0});
  for (const char* side : {"left.png", "right.png"})
    WritePng(before.Path(DatasetPaths::FrameDir(0)) + "/" + side, black);
  WriteManifest(dir, LoadJsonFile(dir + "/manifest.json"), before.frame_count());
  const Dataset after = Dataset::Open(dir);
  EXPECT_NE(after.InputsKey(), before.InputsKey());
  EXPECT_FALSE(IsCached(after, options, 0));
  const FrameProducts q = LoadOrCompute(after, 0, options);
  EXPECT_FALSE(q.from_cache);
  EXPECT_LT(cv::countNonZero(q.disparity > 0), cv::countNonZero(p.disparity > 0) / 10);
}

TEST(Pipeline, WorldProductsPlaceTheLevelProductsWithThePose) {
  const Dataset d = Dataset::Open(WriteSyntheticDataset("ds"));
  const StereoOptions options;
  const FrameProducts p = ComputeFrame(d, 2, options);
  const Pose3& world_from_rover = d.poses()[2].world_from_rover;
  const GroundProducts w = ComputeWorld(p, world_from_rover, options);
  EXPECT_EQ(w.dem.frame, "W");
  // Each L cell, placed by the planar pose, lands on a W cell of nearly the
  // same height (p_W.z = p_L.z + z_rover); cells differ in orientation, so
  // compare where both are measured with several points.
  const Pose2 wl = world_from_rover.ToPose2();
  const double z0 = world_from_rover.translation.z();
  std::vector<double> dz;
  for (int r = 0; r < p.level.dem.georef.height; ++r)
    for (int c = 0; c < p.level.dem.georef.width; ++c) {
      if (!(p.level.dem.count(r, c) >= 4)) continue;
      const Eigen::Vector2d xy = wl * p.level.dem.georef.PixelToWorld(c, r);
      const float hw = w.dem.Height().SampleNearest(xy.x(), xy.y());
      if (std::isfinite(hw)) dz.push_back(std::abs(p.level.dem.mean(r, c) + z0 - hw));
    }
  ASSERT_GT(dz.size(), 2000u);
  std::nth_element(dz.begin(), dz.begin() + dz.size() / 2, dz.end());
  EXPECT_LT(dz[dz.size() / 2], 0.01);  // 5 cm cells on gentle terrain: < 1 cm apart
}

TEST(Pipeline, ComputeDatasetComputesMissingFramesInParallel) {
  const Dataset d = Dataset::Open(WriteSyntheticDataset("ds"));
  const StereoOptions options;
  LoadOrCompute(d, 0, options);
  EXPECT_EQ(ComputeDataset(d, 0, 3, options, 2, false), 2);  // frame 0 was cached
  for (int f = 0; f < 3; ++f) EXPECT_TRUE(IsCached(d, options, f));
  EXPECT_EQ(ComputeDataset(d, 0, 3, options, 2, false), 0);
  // No temporary folder is left behind.
  for (const auto& e : fs::directory_iterator(CacheDir(d, options)))
    EXPECT_NE(e.path().filename().string().rfind(".tmp", 0), 0u) << e.path();
  EXPECT_THROW(ComputeDataset(d, 0, 4, options, 1, false), Error);
}

using testing::RunAlper;

TEST(Pipeline, StereoCommandFillsTheCache) {
  const std::string dir = WriteSyntheticDataset("ds");
  EXPECT_EQ(RunAlper("stereo " + dir + " --frames 1:3 --quiet"), 0);
  const Dataset d = Dataset::Open(dir);
  EXPECT_FALSE(IsCached(d, StereoOptions(), 0));
  EXPECT_TRUE(IsCached(d, StereoOptions(), 1));
  EXPECT_TRUE(IsCached(d, StereoOptions(), 2));
  EXPECT_NE(RunAlper("stereo " + dir + " --frames 2:9"), 0);  // out of range: an error, not a crash
}

TEST(Pipeline, EvalAndBenchCommandsReportTheirFigures) {
  const std::string dir = WriteSyntheticDataset("ds");
  std::string out;
  ASSERT_EQ(RunAlper("stereo-eval " + dir + " --frames 0:1", &out), 0) << out;
  EXPECT_NE(out.find("bad-2px"), std::string::npos) << out;
  EXPECT_NE(out.find("DEM (L, 0.05 m cells)"), std::string::npos) << out;
  ASSERT_EQ(RunAlper("bench stereo --repeat 1", &out), 0) << out;
  EXPECT_NE(out.find("ratio pipeline / bare SGBM"), std::string::npos) << out;
}

}  // namespace
}  // namespace alper::stereo
