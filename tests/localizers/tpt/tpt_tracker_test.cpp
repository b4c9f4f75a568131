// The ZNCC tracker on rendered images (fixture tpt_small: 640x512 pairs every
// 0.5 m): accuracy between acquisitions, magnification, illumination
// invariance, ambiguity and loss.
#include "alper/localizers/tpt/tracker.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "alper/localizers/tpt/frame.h"
#include "alper/localizers/tpt/operator.h"
#include "alper/tests/localizers/tpt/tpt_test_data.h"

namespace alper::tpt {
namespace {

const Dataset& Data() { return testing::SmallDataset(); }

// True pixel and camera depth of a rock's centre (mid-height) in a frame.
Eigen::Vector3d TrueProjection(int frame, const Rock& r) {
  const Pose3 wc = Data().WorldFromCamera(frame, Data().poses()[frame].world_from_rover);
  const Eigen::Vector3d p = wc.Inverse() * Eigen::Vector3d(r.x, r.y, r.z + 0.5 * r.height_m);
  const Eigen::Vector2d px = Data().calib().camera.Project(p);
  return {px.x(), px.y(), p.z()};
}

std::vector<VisibleRock> Rocks() {
  return FindOperatorCandidates(Data(), 0, OperatorOptions()).tie_candidates;
}

TEST(TptTracker, RelocatesRocksInTheNextAcquisitionToAPixel) {
  const TrackerOptions o;
  const auto a = BuildPyramid(Data().LoadLeft(0), o.pyramid_levels);
  const auto b = BuildPyramid(Data().LoadLeft(1), o.pyramid_levels);
  const auto rocks = Rocks();
  ASSERT_GE(rocks.size(), 5u);
  std::vector<double> errors;
  for (const VisibleRock& v : rocks) {
    const Eigen::Vector3d p0 = TrueProjection(0, v.rock), p1 = TrueProjection(1, v.rock);
    const FeatureTemplate t = MakeTemplate(a, p0.head<2>(), p0.z(), 0, o);
    // A prediction 8 px off, as odometry errors make it.
    const TrackResult r = TrackFeature(b, {&t, p1.head<2>() + Eigen::Vector2d(6, -5), p1.z()}, o);
    if (!r.found) {
      ADD_FAILURE() << "rock " << v.rock.id << ": " << r.reason;
      continue;
    }
    EXPECT_GT(r.zncc, 0.8);
    errors.push_back((r.pixel - p1.head<2>()).norm());
  }
  ASSERT_FALSE(errors.empty());
  std::sort(errors.begin(), errors.end());
  // Sub-pixel peaks; the template shows the rock's surface, which moves with
  // a parallax of a fraction of a pixel against its centre over 0.5 m.
  EXPECT_LT(errors[errors.size() / 2], 1.0) << "median error, px";
  EXPECT_LT(errors.back(), 2.5) << "largest error, px";
}

TEST(TptTracker, MagnifiesTheTemplateByTheRangeRatio) {
  TrackerOptions o;
  const cv::Mat1b left = Data().LoadLeft(0);
  const auto rocks = Rocks();
  ASSERT_FALSE(rocks.empty());
  const VisibleRock& v = rocks.front();
  const Eigen::Vector3d p0 = TrueProjection(0, v.rock);
  // The rover 1.4 times nearer: the image zoomed by 1.4 about the rock.
  const double zoom = 1.4;
  const cv::Matx23d m(zoom, 0, (1 - zoom) * p0.x() + 7, 0, zoom, (1 - zoom) * p0.y() - 4);
  cv::Mat1b zoomed;
  cv::warpAffine(left, zoomed, m, left.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const Eigen::Vector2d truth(p0.x() + 7, p0.y() - 4);
  const auto a = BuildPyramid(left, o.pyramid_levels), b = BuildPyramid(zoomed, o.pyramid_levels);
  const FeatureTemplate t = MakeTemplate(a, p0.head<2>(), p0.z(), 0, o);
  const TrackResult scaled = TrackFeature(b, {&t, truth, p0.z() / zoom}, o);
  ASSERT_TRUE(scaled.found) << scaled.reason;
  EXPECT_NEAR(scaled.scale, zoom, 1e-12);
  EXPECT_LT((scaled.pixel - truth).norm(), 0.5) << "px";
  EXPECT_GT(scaled.zncc, 0.95);
  // Without the magnification the same template matches worse.
  o.min_zncc = -0.99;
  o.reanchor_zncc = 1;
  const TrackResult plain = TrackFeature(b, {&t, truth, p0.z()}, o);
  EXPECT_GT(scaled.zncc - plain.zncc, 0.03) << "scaled " << scaled.zncc << ", plain " << plain.zncc;
}

TEST(TptTracker, IsInsensitiveToIlluminationGainAndOffset) {
  const TrackerOptions o;
  const cv::Mat1b left = Data().LoadLeft(0);
  cv::Mat1b darker;
  left.convertTo(darker, CV_8U, 0.55, 40);  // gain and offset, no clipping (255 -> 180)
  const auto a = BuildPyramid(left, o.pyramid_levels), b = BuildPyramid(darker, o.pyramid_levels);
  const auto same = BuildPyramid(left, o.pyramid_levels);
  for (const VisibleRock& v : Rocks()) {
    const FeatureTemplate t = MakeTemplate(a, v.pixel, v.range_m, 0, o);
    const TrackRequest req{&t, v.pixel + Eigen::Vector2d(-9, 4), v.range_m};
    const TrackResult r = TrackFeature(b, req, o);
    const TrackResult ref = TrackFeature(same, req, o);
    ASSERT_TRUE(r.found && ref.found) << r.reason << ref.reason;
    // The same answer as under the original light, up to the rounding of
    // the darkened image to 8 bits; and the right place, up to the
    // sub-pixel interpolation of the template (0.2 px).
    EXPECT_LT((r.pixel - ref.pixel).norm(), 0.05) << "rock " << v.rock.id;
    EXPECT_NEAR(r.zncc, ref.zncc, 0.01) << "rock " << v.rock.id;
    EXPECT_LT((r.pixel - v.pixel).norm(), 0.2) << "rock " << v.rock.id;
  }
}

TEST(TptTracker, TwoCopiesOfATargetAreAmbiguous) {
  const TrackerOptions o;
  cv::Mat1b left = Data().LoadLeft(0).clone();
  const auto rocks = Rocks();
  ASSERT_FALSE(rocks.empty());
  const VisibleRock& v = rocks.front();
  const auto a = BuildPyramid(left, o.pyramid_levels);
  const FeatureTemplate t = MakeTemplate(a, v.pixel, v.range_m, 0, o);
  // Paste the rock's surroundings 26 px to the right (inside the search window).
  const int u = static_cast<int>(std::lround(v.pixel.x())), w = static_cast<int>(std::lround(v.pixel.y()));
  const cv::Rect src(u - 12, w - 12, 25, 25), dst(u + 14, w - 12, 25, 25);
  ASSERT_EQ(src & cv::Rect(0, 0, left.cols, left.rows), src);
  ASSERT_EQ(dst & cv::Rect(0, 0, left.cols, left.rows), dst);
  left(src).clone().copyTo(left(dst));
  const auto b = BuildPyramid(left, o.pyramid_levels);
  const TrackResult r = TrackFeature(b, {&t, v.pixel + Eigen::Vector2d(13, 0), v.range_m}, o);
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.reason.rfind("ambiguous", 0), 0u) << r.reason;
}

TEST(TptTracker, ATargetThatIsNotThereIsLost) {
  const TrackerOptions o;
  const cv::Mat1b left = Data().LoadLeft(0);
  const auto rocks = Rocks();
  ASSERT_FALSE(rocks.empty());
  const VisibleRock& v = rocks.front();
  const auto a = BuildPyramid(left, o.pyramid_levels);
  const FeatureTemplate t = MakeTemplate(a, v.pixel, v.range_m, 0, o);
  // The rock's neighbourhood replaced by white noise: nothing correlates.
  cv::Mat1b wiped = left.clone();
  const cv::Rect area(static_cast<int>(v.pixel.x()) - 60, static_cast<int>(v.pixel.y()) - 60, 120, 120);
  const cv::Rect roi = area & cv::Rect(0, 0, left.cols, left.rows);
  cv::RNG noise(11);  // seeded: the same image every run
  cv::Mat1b patch(roi.size());
  noise.fill(patch, cv::RNG::NORMAL, 120, 20);
  patch.copyTo(wiped(roi));
  const TrackResult r = TrackFeature(BuildPyramid(wiped, o.pyramid_levels), {&t, v.pixel, v.range_m}, o);
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.reason.rfind("low correlation", 0), 0u) << r.reason;
}

}  // namespace
}  // namespace alper::tpt
