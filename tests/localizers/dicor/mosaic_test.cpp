// Acquisition buffer (what is kept, what is dropped) and the orthomosaic
// (placement by the input pose, most recent on top, grid alignment).
#include <cmath>

#include <gtest/gtest.h>

#include "alper/localizers/dicor/local_ortho.h"
#include "alper/localizers/dicor/mosaic.h"
#include "alper/localizers/dicor/preprocess.h"

namespace alper::dicor {
namespace {

// A fan-shaped footprint 1-12 m ahead, +-32 deg, in L at 0.25 m, of constant
// value 1 (pre-processing is not under test here).
LocalOrtho Fan(float value = 1.f) {
  LocalOrtho o;
  o.image = Raster({0.0, 7.0, 0.25, 52, 56}, std::numeric_limits<float>::quiet_NaN());
  for (int r = 0; r < o.image.data.rows; ++r)
    for (int c = 0; c < o.image.data.cols; ++c) {
      const Eigen::Vector2d p = o.image.georef.PixelToWorld(c, r);
      if (p.norm() >= 1.0 && p.norm() <= 12.0 && std::abs(p.y()) <= std::tan(0.56) * p.x())
        o.image.data(r, c) = value;
    }
  return o;
}

PreparedFrame Prepared(const LocalOrtho& o, int frame = 0) {
  PreprocessOptions none;
  none.method = "none";
  PreparedFrame p = PrepareFrame(frame, o, none, 0.0);
  p.image = o.image.data.clone();  // keep raw values to trace pixels
  p.image.setTo(0.f, p.valid == 0);
  return p;
}

TEST(DicorBuffer, KeepsOneAcquisitionPerMetreAndAHalfOfTheLastTwelveMetres) {
  const PreparedFrame f = Prepared(Fan());
  AcquisitionBuffer buffer{BufferOptions()};
  const double step = 0.3;  // the paper's datasets
  std::vector<double> kept_at;
  for (int i = 0; i <= 100; ++i) {  // 30 m straight east
    if (buffer.Update(f, Pose2(i * step, 0, 0), i * step)) kept_at.push_back(i * step);
  }
  ASSERT_GE(kept_at.size(), 20u);
  for (size_t i = 1; i < kept_at.size(); ++i) {
    const double gap = kept_at[i] - kept_at[i - 1];
    // Kept when the footprint moved >= 1.2 m: every 4th acquisition at 0.3 m.
    EXPECT_GE(gap, 1.2 - 1e-9);
    EXPECT_LE(gap, 1.5 + 1e-9);
  }
  const auto& e = buffer.entries();
  // 12 m driven / 1.2 m = 10 entries (+ the one on the boundary).
  EXPECT_GE(e.size(), 9u);
  EXPECT_LE(e.size(), 11u);
  EXPECT_LE(30.0 - e.front().distance_m, BufferOptions().max_driven_m + 1e-9);
}

TEST(DicorBuffer, TurningOnTheSpotChangesTheFootprint) {
  const PreparedFrame f = Prepared(Fan());
  AcquisitionBuffer buffer{BufferOptions()};
  int kept = 0;
  // 5 deg per acquisition, no translation: the footprint centroid (~8 m
  // ahead) moves 0.7 m each time, so one in two is kept.
  for (int i = 0; i < 8; ++i) kept += buffer.Update(f, Pose2(0, 0, DegToRad(5.0 * i)), 0.0);
  EXPECT_EQ(kept, 4);
}

TEST(DicorBuffer, DropsEntriesFarFromTheCurrentPosition) {
  const PreparedFrame f = Prepared(Fan());
  AcquisitionBuffer buffer{BufferOptions()};
  buffer.Update(f, Pose2(0, 0, 0), 0.0);
  buffer.Update(f, Pose2(2, 0, 0), 2.0);
  // A jump of the input pose (e.g. a new fix) far from the old entries.
  buffer.Update(f, Pose2(30, 0, 0), 3.0);
  ASSERT_EQ(buffer.entries().size(), 1u);
  EXPECT_DOUBLE_EQ(buffer.entries().front().world_from_level.x, 30.0);
}

TEST(DicorBuffer, AnEmptyAcquisitionIsNotKept) {
  AcquisitionBuffer buffer{BufferOptions()};
  EXPECT_FALSE(buffer.Update(PreparedFrame(), Pose2(0, 0, 0), 0.0));
  EXPECT_TRUE(buffer.entries().empty());
}

TEST(DicorMosaic, PlacesALayerByItsPoseAndAlignsOnTheCoarseGrid) {
  LocalOrtho o = Fan(1.f);
  // One marked cell at L (6.125, 0.125) (a cell centre).
  const Eigen::Vector2d mark_l(6.125, 0.125);
  const Eigen::Vector2d px = o.image.georef.WorldToPixel(mark_l.x(), mark_l.y());
  o.image.data(static_cast<int>(std::lround(px.y())), static_cast<int>(std::lround(px.x()))) = 50.f;
  const PreparedFrame f = Prepared(o);
  const Georef orbital{-50.0, 50.0, 0.25, 400, 400};
  const Pose2 pose(10.3, -4.1, DegToRad(30.0));
  const Mosaic m = BuildMosaic({{&f, pose}}, orbital, 2);
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.col0 % 2, 0);
  EXPECT_EQ(m.row0 % 2, 0);
  EXPECT_EQ(m.image.cols % 2, 0);
  EXPECT_EQ(m.image.rows % 2, 0);
  EXPECT_DOUBLE_EQ(m.georef.x0, orbital.x0 + m.col0 * 0.25);
  // The mark's bilinear spread is centred on pose * mark_l.
  double sw = 0, sx = 0, sy = 0;
  for (int r = 0; r < m.image.rows; ++r)
    for (int c = 0; c < m.image.cols; ++c) {
      const double w = std::max(0.0, m.image(r, c) - 1.0);
      const Eigen::Vector2d p = m.georef.PixelToWorld(c, r);
      sw += w;
      sx += w * p.x();
      sy += w * p.y();
    }
  const Eigen::Vector2d expected = pose * mark_l;
  // A bilinear resampling moves a point's centroid by much less than a
  // pixel; 0.05 m = a fifth of one.
  EXPECT_NEAR(sx / sw, expected.x(), 0.05);
  EXPECT_NEAR(sy / sw, expected.y(), 0.05);
  // The footprint area is preserved (75 m^2 fan: about 1200 cells).
  EXPECT_NEAR(m.valid_count, f.valid_count, 0.05 * f.valid_count);
}

TEST(DicorMosaic, TheMostRecentLayerIsOnTop) {
  const PreparedFrame old_frame = Prepared(Fan(1.f), 0), new_frame = Prepared(Fan(2.f), 1);
  const Georef orbital{-50.0, 50.0, 0.25, 400, 400};
  const Mosaic m = BuildMosaic({{&old_frame, Pose2(0, 0, 0)}, {&new_frame, Pose2(3, 0, 0)}},
                               orbital, 2);
  // Where both overlap (8 m ahead of the first pose), the newer one shows.
  const Eigen::Vector2d p = m.georef.WorldToPixel(8.0, 0.0);
  const int c = static_cast<int>(std::lround(p.x())), r = static_cast<int>(std::lround(p.y()));
  EXPECT_EQ(m.layer(r, c), 1);
  EXPECT_FLOAT_EQ(m.image(r, c), 2.f);
  // Only the old one covers 1.5 m ahead of the first pose.
  const Eigen::Vector2d q = m.georef.WorldToPixel(1.5, 0.0);
  EXPECT_EQ(m.layer(static_cast<int>(std::lround(q.y())), static_cast<int>(std::lround(q.x()))), 0);
}

TEST(DicorMosaic, NoLayerNoPixel) {
  const Mosaic m = BuildMosaic({}, Georef{-50.0, 50.0, 0.25, 400, 400}, 2);
  EXPECT_TRUE(m.empty());
}

// A layer placed far beyond the orbital map (an input pose 1e12 m off) is
// cut, not turned into out-of-range pixel indices.
TEST(DicorMosaic, ALayerFarOffTheMapIsCut) {
  LocalOrtho lo;
  lo.image.georef = Georef{1.0, 4.0, 0.25, 32, 32};
  lo.image.data = cv::Mat1f(32, 32, 1.f);
  const PreparedFrame f = PrepareFrame(0, lo, PreprocessOptions(), 1.5);
  for (const double x : {1e12, -1e12, 1e300}) {
    const Mosaic m = BuildMosaic({{&f, Pose2(x, 0, 0)}}, Georef{-50.0, 50.0, 0.25, 400, 400}, 2);
    EXPECT_TRUE(m.empty()) << x;
  }
  // Beside a layer on the map, the far one adds nothing.
  const Mosaic near = BuildMosaic({{&f, Pose2(0, 0, 0)}}, Georef{-50.0, 50.0, 0.25, 400, 400}, 2);
  const Mosaic both = BuildMosaic({{&f, Pose2(1e300, 0, 0)}, {&f, Pose2(0, 0, 0)}}, Georef{-50.0, 50.0, 0.25, 400, 400}, 2);
  EXPECT_GT(near.valid_count, 0);
  EXPECT_EQ(both.valid_count, near.valid_count);
}

}  // namespace
}  // namespace alper::dicor
