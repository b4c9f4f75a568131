// DICOR on a dataset rendered by the real generator (the shared `tiny`
// fixture: 5 frames of 160x128 px at 2 render samples, 2 m of straight
// traverse on a 20 m site): per-frame orthoimages from the stereo products
// with the flat-ground fallback, their cache, and what the localiser answers
// on images this poor. (Accuracy on full-size datasets: docs/dicor.md.)
#include <filesystem>

#include <gtest/gtest.h>

#include "alper/core/dataset.h"
#include "alper/localizers/dicor/dicor.h"
#include "alper/tests/core/test_dataset.h"

namespace alper::dicor {
namespace {
namespace fs = std::filesystem;

// A private copy of the fixture (this test writes DIR/derived/dicor).
std::string TinyCopy() {
  const std::string src = std::string(ALPER_BINARY_DIR) + "/test-data/tiny";
  if (!fs::exists(src + "/manifest.json")) return "";
  const std::string dst = testing::FreshDir("tiny");
  fs::copy(src, dst, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  fs::remove_all(dst + "/derived");
  return dst;
}

DicorOptions QuietOptions() {
  DicorOptions o;
  o.ortho.progress = false;
  o.ortho.threads = 1;
  return o;
}

TEST(DicorDataset, OrthoimagesAreMadeCachedAndReadBackIdentical) {
  const std::string dir = TinyCopy();
  if (dir.empty()) GTEST_SKIP() << "fixture test-data/tiny missing (ctest runs it first)";
  const Dataset d = Dataset::Open(dir);
  const DicorOptions o = QuietOptions();
  const std::vector<LocalOrtho> first = LoadOrMakeDatasetOrthos(d, o.ortho);
  ASSERT_EQ(static_cast<int>(first.size()), d.frame_count());
  const std::string cache = DicorCacheDir(d, o.ortho);
  EXPECT_TRUE(fs::exists(cache + "/000000.json"));
  EXPECT_TRUE(fs::exists(cache + "/options.json"));
  const std::vector<LocalOrtho> again = LoadOrMakeDatasetOrthos(d, o.ortho);
  for (size_t i = 0; i < first.size(); ++i) {
    EXPECT_TRUE(first[i].image.georef == again[i].image.georef);
    // The cache stores float32 EXR: exactly the same values (NaN where invalid).
    EXPECT_EQ(cv::norm(first[i].ValidMask(), again[i].ValidMask(), cv::NORM_INF), 0.0);
    cv::Mat1f a = first[i].image.data.clone(), b = again[i].image.data.clone();
    a.setTo(0, first[i].ValidMask() == 0);
    b.setTo(0, again[i].ValidMask() == 0);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "frame " << i;
    EXPECT_DOUBLE_EQ(first[i].image.georef.resolution_m, d.ortho_info().georef.resolution_m);
  }
}

TEST(DicorDataset, FlatGroundFallbackOnlyAddsCells) {
  const std::string dir = TinyCopy();
  if (dir.empty()) GTEST_SKIP() << "fixture test-data/tiny missing";
  const Dataset d = Dataset::Open(dir);
  OrthoSourceOptions with = QuietOptions().ortho, without = with;
  without.flat_ground_fallback = false;
  for (int f = 0; f < d.frame_count(); ++f) {
    const LocalOrtho a = MakeDatasetOrtho(d, f, with), b = MakeDatasetOrtho(d, f, without);
    const int na = a.CountValid(), nb = b.CountValid();
    // With fx = 139 px the stereo range bound (sigma_Z <= 0.2 m) is 4.7 m: the
    // DEM covers ~1.3-4.7 m ahead, ~200 cells; the plane extends the view to
    // the 12 m x 12 m grid, so the fallback must add cells.
    EXPECT_GT(nb, 100) << "frame " << f;
    EXPECT_GT(na, nb + 100) << "frame " << f;
    // Never a cell the stereo ortho had and the fallback lost.
    EXPECT_EQ(cv::countNonZero(b.ValidMask() & ~a.ValidMask()), 0) << "frame " << f;
  }
}

TEST(DicorDataset, NoFallbackWhereTheGroundIsNotAPlane) {
  // The gate: with a 1 mm tolerance no measured DEM is a plane (micro-relief
  // alone is 1.5 cm r.m.s.), so the orthoimage is stereo's own.
  const std::string dir = TinyCopy();
  if (dir.empty()) GTEST_SKIP() << "fixture test-data/tiny missing";
  const Dataset d = Dataset::Open(dir);
  OrthoSourceOptions strict = QuietOptions().ortho, without = strict;
  strict.max_plane_rms_m = 0.001;
  without.flat_ground_fallback = false;
  for (int f = 0; f < d.frame_count(); ++f)
    EXPECT_EQ(MakeDatasetOrtho(d, f, strict).CountValid(), MakeDatasetOrtho(d, f, without).CountValid())
        << "frame " << f;
}

TEST(DicorDataset, NoWrongEstimateOnPoorImages) {
  // 2 render samples and 160 px images: the mosaic barely correlates with the
  // orbital map. An estimate, if any, must be right; otherwise the reason.
  const std::string dir = TinyCopy();
  if (dir.empty()) GTEST_SKIP() << "fixture test-data/tiny missing";
  const Dataset d = Dataset::Open(dir);
  DicorOptions o = QuietOptions();
  o.buffer.min_entries = 1;  // 2 m of traverse only
  const auto factory = MakeDicorFactory(d, o);
  auto run = factory->NewDicorRun(0);
  const Eigen::Vector2d offset(1.1, -0.7);
  double distance = 0;
  for (int f = 0; f < d.frame_count(); ++f) {
    const Pose2 truth = d.poses()[f].world_from_rover.ToPose2();
    if (f > 0)
      distance +=
          (truth.translation() - d.poses()[f - 1].world_from_rover.ToPose2().translation()).norm();
    loc::LocalizerInput in;
    in.frame = f;
    in.world_from_rover = Pose2(truth.x + offset.x(), truth.y + offset.y(), truth.yaw);
    in.covariance = Eigen::Vector3d(1.5 * 1.5, 1.5 * 1.5, 1e-4).asDiagonal();
    in.distance_m = distance;
    const loc::LocalizerEstimate e = run->Process(in);
    std::printf("frame %d: %s\n", f, run->last_report().BriefReport().c_str());
    EXPECT_FALSE(e.has_yaw);
    if (e.estimated) {
      // The paper's success threshold (5 HiRISE pixels).
      EXPECT_LT((e.world_from_rover.translation() - truth.translation()).norm(), 1.25)
          << "frame " << f;
    } else {
      EXPECT_FALSE(e.reason.empty()) << "frame " << f;
    }
  }
}

}  // namespace
}  // namespace alper::dicor
