#include "alper/stereo/disparity.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::stereo {

cv::Ptr<cv::StereoSGBM> MakeSgbm(const DisparityOptions& o, int num_disparities) {
  int mode = cv::StereoSGBM::MODE_SGBM;
  if (o.mode == "hh") mode = cv::StereoSGBM::MODE_HH;
  else if (o.mode == "3way") mode = cv::StereoSGBM::MODE_SGBM_3WAY;
  else if (o.mode == "hh4") mode = cv::StereoSGBM::MODE_HH4;
  const int area = o.block_size * o.block_size;  // one channel
  return cv::StereoSGBM::create(/*minDisparity=*/0, num_disparities, o.block_size, o.p1 * area,
                                o.p2 * area, o.lr_max_diff_px, o.pre_filter_cap,
                                o.uniqueness_ratio, o.speckle_window_px, o.speckle_range_px,
                                mode);
}

cv::Mat1f DisparityToFloat(const cv::Mat& d16, int min_disparity) {
  CV_Assert(d16.type() == CV_16S);
  cv::Mat1f out(d16.size());
  const int invalid = (min_disparity - 1) * 16;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int r = 0; r < d16.rows; ++r) {
    const short* in = d16.ptr<short>(r);
    float* o = out[r];
    for (int c = 0; c < d16.cols; ++c) o[c] = in[c] <= invalid ? nan : in[c] * (1.0f / 16.0f);
  }
  return out;
}

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

cv::Mat1f RunSgbm(cv::StereoSGBM& sgbm, const cv::Mat& left, const cv::Mat& right, bool pad,
                  int num_disparities) {
  cv::Mat d16;
  if (!pad) {
    sgbm.compute(left, right, d16);
    return DisparityToFloat(d16, 0);
  }
  // SGBM leaves the first num_disparities columns unmatched; with a black band
  // on the left of both images they are matched against the whole search range
  // (a match inside the band is a black-vs-texture cost and loses).
  cv::Mat pl, pr;
  cv::copyMakeBorder(left, pl, 0, 0, num_disparities, 0, cv::BORDER_CONSTANT, 0);
  cv::copyMakeBorder(right, pr, 0, 0, num_disparities, 0, cv::BORDER_CONSTANT, 0);
  sgbm.compute(pl, pr, d16);
  return DisparityToFloat(d16.colRange(num_disparities, d16.cols), 0);
}

// Forward-warps the left disparities into the right image keeping the largest
// (nearest) one per right pixel; a left pixel whose right pixel holds a
// disparity larger by more than `tol` is hidden there, hence invalid.
void OcclusionCheck(cv::Mat1f* disparity, float tol) {
  cv::Mat1f& d = *disparity;
  std::vector<float> nearest(d.cols);
  for (int r = 0; r < d.rows; ++r) {
    float* row = d[r];
    std::fill(nearest.begin(), nearest.end(), -1.0f);
    for (int x = 0; x < d.cols; ++x) {
      const float v = row[x];
      if (!(v >= 0)) continue;
      const int xr = static_cast<int>(std::floor(x - v + 0.5f));
      if (xr >= 0 && v > nearest[xr]) nearest[xr] = v;
    }
    for (int x = 0; x < d.cols; ++x) {
      const float v = row[x];
      if (!(v >= 0)) continue;
      const int xr = static_cast<int>(std::floor(x - v + 0.5f));
      if (xr < 0 || nearest[xr] > v + tol) row[x] = kNaN;
    }
  }
}

// Classic left-right check against an independently computed right map.
void CrossCheck(cv::Mat1f* disparity, const cv::Mat1f& right_disparity, float tol) {
  cv::Mat1f& d = *disparity;
  for (int r = 0; r < d.rows; ++r) {
    float* row = d[r];
    const float* rr = right_disparity[r];
    for (int x = 0; x < d.cols; ++x) {
      const float v = row[x];
      if (!(v >= 0)) continue;
      const int xr = static_cast<int>(std::lround(x - v));
      if (xr < 0 || !(std::abs(rr[xr] - v) <= tol)) row[x] = kNaN;
    }
  }
}

// Invalidates the disparities whose left window (side `block`) has a
// standard deviation of the grey levels below `min_std`: there SGBM's costs
// are flat and its disparity is arbitrary.
void TextureCheck(cv::Mat1f* disparity, const cv::Mat& left, int block, double min_std) {
  cv::Mat1f img, mean, mean2;
  left.convertTo(img, CV_32F);
  cv::boxFilter(img, mean, CV_32F, cv::Size(block, block), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  cv::boxFilter(img.mul(img), mean2, CV_32F, cv::Size(block, block), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  const float min_var = static_cast<float>(min_std * min_std);
  cv::Mat1f& d = *disparity;
  for (int r = 0; r < d.rows; ++r) {
    float* row = d[r];
    const float *m = mean[r], *m2 = mean2[r];
    for (int x = 0; x < d.cols; ++x)
      if (m2[x] - m[x] * m[x] < min_var) row[x] = kNaN;
  }
}

}  // namespace

cv::Mat1f ComputeDisparity(const cv::Mat& left, const cv::Mat& right, const DisparityOptions& o,
                           int num_disparities, const std::string& what) {
  if (left.empty() || right.empty())
    throw Error(what + ": empty image (" + (left.empty() ? "left" : "right") + ")");
  if (left.size() != right.size())
    throw Error(what + ": left is " + std::to_string(left.cols) + "x" + std::to_string(left.rows) +
                " px but right is " + std::to_string(right.cols) + "x" +
                std::to_string(right.rows) + " px");
  if (left.type() != CV_8UC1 || right.type() != CV_8UC1)
    throw Error(what + ": images must be 8-bit grey");
  if (num_disparities >= left.cols)
    throw Error(what + ": num_disparities " + std::to_string(num_disparities) +
                " is not smaller than the image width " + std::to_string(left.cols));
  o.Check();
  const auto sgbm = MakeSgbm(o, num_disparities);
  cv::Mat1f d = RunSgbm(*sgbm, left, right, o.pad_left, num_disparities);
  if (o.lr_check == "warp") {
    OcclusionCheck(&d, static_cast<float>(o.lr_tolerance_px));
  } else if (o.lr_check == "full") {
    // The right image's disparity: the mirrored pair has the right image as reference.
    cv::Mat fl, fr;
    cv::flip(right, fl, 1);
    cv::flip(left, fr, 1);
    cv::Mat1f dr_flipped = RunSgbm(*sgbm, fl, fr, o.pad_left, num_disparities), dr;
    cv::flip(dr_flipped, dr, 1);
    CrossCheck(&d, dr, static_cast<float>(o.lr_tolerance_px));
  }
  if (o.min_texture_std > 0) TextureCheck(&d, left, o.block_size, o.min_texture_std);
  return d;
}

RectificationCheck MeasureVerticalOffset(const cv::Mat1b& left, const cv::Mat1b& right) {
  auto orb = cv::ORB::create(2000);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  orb->detectAndCompute(left, cv::noArray(), kl, dl);
  orb->detectAndCompute(right, cv::noArray(), kr, dr);
  RectificationCheck out;
  if (dl.empty() || dr.empty()) return out;
  cv::BFMatcher matcher(cv::NORM_HAMMING, /*crossCheck=*/true);
  std::vector<cv::DMatch> matches;
  matcher.match(dl, dr, matches);
  std::vector<double> dv;
  for (const auto& m : matches) {
    if (m.distance > 40) continue;  // of 256 bits: keeps confident matches only
    dv.push_back(std::abs(kl[m.queryIdx].pt.y - kr[m.trainIdx].pt.y));
  }
  out.matches = static_cast<int>(dv.size());
  if (dv.empty()) return out;
  std::nth_element(dv.begin(), dv.begin() + dv.size() / 2, dv.end());
  out.median_abs_dv_px = dv[dv.size() / 2];
  return out;
}

RectificationCheck RequireRectified(const cv::Mat1b& left, const cv::Mat1b& right,
                                    double max_dv_px, const std::string& what) {
  const RectificationCheck c = MeasureVerticalOffset(left, right);
  if (c.matches >= 20 && c.median_abs_dv_px > max_dv_px) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  ": the pair is given as rectified but matched features are %.2f px apart "
                  "vertically (median of %d matches, limit %.2f px); give the full calibration "
                  "(\"rectified\": false, K, distortion, R, T) to rectify it",
                  c.median_abs_dv_px, c.matches, max_dv_px);
    throw Error(what + buf);
  }
  return c;
}

}  // namespace alper::stereo
