// Disparity on the Middlebury "Aloe" pair (Debian's opencv-doc copy, in
// tests/data/aloe) and the errors of bad pairs.
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/stereo/disparity.h"
#include "alper/stereo/evaluate.h"
#include "alper/stereo/pair.h"

namespace alper::stereo {
namespace {

const std::string kAloe = std::string(ALPER_TEST_DATA_DIR) + "/aloe/";

struct Aloe {
  cv::Mat1b left, right;
  cv::Mat1f gt;  // half-size disparity, px; 0 = unknown
};

// Half size: INTER_AREA images; the GT (full-size
// disparities, 0 = unknown) nearest-sampled and halved.
Aloe HalfAloe() {
  Aloe a;
  cv::resize(ReadGrayImage(kAloe + "aloeL.jpg"), a.left, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(ReadGrayImage(kAloe + "aloeR.jpg"), a.right, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::Mat1f full;
  ReadGrayImage(kAloe + "aloeGT.png").convertTo(full, CV_32F);
  cv::resize(full, a.gt, a.left.size(), 0, 0, cv::INTER_NEAREST);
  a.gt *= 0.5;
  return a;
}

std::string ErrorText(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Disparity, AloeHalfSizeMeetsAccuracyAndDensity) {
  const Aloe a = HalfAloe();
  ASSERT_EQ(a.left.cols, 641);
  double lo, hi;
  cv::minMaxLoc(a.gt, &lo, &hi, nullptr, nullptr, a.gt > 0);
  ASSERT_LT(hi, 112);  // the search range below covers the scene
  const DisparityOptions o;  // the defaults: what the datasets use
  const cv::Mat1f d = ComputeDisparity(a.left, a.right, o, 112, "aloe");
  const DisparityScore s = ScoreDisparity(d, a.gt);
  std::printf("Aloe half size: density %.4f, bad-2px returned %.4f, bad-1px returned %.4f, "
              "bad-2px all %.4f, RMS inliers %.3f px\n",
              s.density, s.bad2_returned, s.bad1_returned, s.bad2_all, s.rms_inlier_px);
  // The targets: bad-2px on returned pixels <= 5 %, density >= 72 %.
  // Measured 3.0 % and 85.4 % (docs/stereo.md); the margins absorb OpenCV
  // builds that round differently, not a regression of several points.
  EXPECT_LE(s.bad2_returned, 0.05);
  EXPECT_GE(s.density, 0.72);
  EXPECT_LE(s.bad2_returned, 0.04);
  EXPECT_GE(s.density, 0.82);
  // 1/16 px steps from SGBM's sub-pixel fit: inliers are far better than 1 px.
  EXPECT_LT(s.rms_inlier_px, 0.4);
}

TEST(Disparity, LeftPaddingRecoversTheBorderBand) {
  const Aloe a = HalfAloe();
  DisparityOptions o;
  o.pad_left = false;
  const DisparityScore bare = ScoreDisparity(ComputeDisparity(a.left, a.right, o, 112), a.gt);
  o.pad_left = true;
  const DisparityScore padded = ScoreDisparity(ComputeDisparity(a.left, a.right, o, 112), a.gt);
  // Without padding the first 112 of 641 columns (17 %) are never matched.
  EXPECT_GT(padded.density - bare.density, 0.10);
  // ... and the recovered band is not worse than the rest (bad-2px within 1 point).
  EXPECT_LT(padded.bad2_returned, bare.bad2_returned + 0.01);
}

TEST(Disparity, InvalidIsNaNAndValuesAreInRange) {
  const Aloe a = HalfAloe();
  const cv::Mat1f d = ComputeDisparity(a.left, a.right, DisparityOptions(), 112);
  ASSERT_EQ(d.size(), a.left.size());
  int nan = 0, out = 0;
  for (float v : d) {
    if (std::isnan(v)) ++nan;
    else if (v < 0 || v > 112) ++out;
  }
  EXPECT_EQ(out, 0);
  EXPECT_GT(nan, 0);  // occlusions exist in Aloe
}

// A uniform sky over the Aloe pair (its top 40 rows grey 200 in both
// images): SGBM gives part of it disparities, which the cloud would place
// as a wall (on generated frames, the sky's rows made walls 1.5 m high at
// 3.6 m); the texture check leaves the sky unmatched and the rest as it was.
TEST(Disparity, AUniformSkyIsNotMatched) {
  Aloe a = HalfAloe();
  const int sky_rows = 40;
  a.left.rowRange(0, sky_rows).setTo(200);
  a.right.rowRange(0, sky_rows).setTo(200);
  DisparityOptions o;
  o.min_texture_std = 0;
  const cv::Mat1f bare = ComputeDisparity(a.left, a.right, o, 112);
  o = DisparityOptions();
  const cv::Mat1f checked = ComputeDisparity(a.left, a.right, o, 112);
  auto valid = [](const cv::Mat1f& d, int r0, int r1) {
    int n = 0;
    for (int r = r0; r < r1; ++r)
      for (int c = 0; c < d.cols; ++c) n += !std::isnan(d(r, c));
    return n;
  };
  const int inside = sky_rows - o.block_size / 2;  // rows whose whole window is sky
  EXPECT_GT(valid(bare, 0, inside), 1000);  // the fault the check removes
  EXPECT_EQ(valid(checked, 0, inside), 0);
  const int rest_bare = valid(bare, sky_rows + o.block_size, bare.rows);
  const int rest = valid(checked, sky_rows + o.block_size, checked.rows);
  EXPECT_GT(rest, 0.98 * rest_bare) << rest << " of " << rest_bare;  // 98.4 %: Aloe has flat patches
  o.min_texture_std = -1;
  EXPECT_NE(ErrorText([&] { o.Check(); }).find("disparity.min_texture_std"), std::string::npos);
}

TEST(Disparity, BadPairsGiveClearErrors) {
  const Aloe a = HalfAloe();
  const DisparityOptions o;
  EXPECT_NE(ErrorText([&] { ComputeDisparity(a.left, a.right.colRange(0, 600), o, 112, "pair"); })
                .find("pair: left is 641x555 px but right is 600x555 px"),
            std::string::npos);
  EXPECT_NE(ErrorText([&] { ComputeDisparity(cv::Mat1b(), a.right, o, 112, "pair"); })
                .find("pair: empty image (left)"),
            std::string::npos);
  EXPECT_NE(ErrorText([&] { ComputeDisparity(a.left, a.right, o, 1024, "pair"); })
                .find("num_disparities 1024 is not smaller than the image width 641"),
            std::string::npos);
}

TEST(Rectification, AloeIsRectifiedAndAShiftedPairIsNot) {
  const Aloe a = HalfAloe();
  const RectificationCheck ok = RequireRectified(a.left, a.right, 1.0, "aloe");
  EXPECT_GE(ok.matches, 100);
  EXPECT_LT(ok.median_abs_dv_px, 0.5);
  // The right image moved down by 3 px: what a pair that is not rectified looks like.
  cv::Mat1b shifted;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, 0, 0, 1, 3);
  cv::warpAffine(a.right, shifted, m, a.right.size());
  const RectificationCheck bad = MeasureVerticalOffset(a.left, shifted);
  EXPECT_NEAR(bad.median_abs_dv_px, 3.0, 0.5);
  const std::string err = ErrorText([&] { RequireRectified(a.left, shifted, 1.0, "aloe"); });
  EXPECT_NE(err.find("aloe: the pair is given as rectified but matched features are"),
            std::string::npos)
      << err;
}

}  // namespace
}  // namespace alper::stereo
