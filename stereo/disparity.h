#pragma once

#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "alper/stereo/options.h"

namespace alper::stereo {

// The configured OpenCV matcher for `num_disparities` (see
// DisparityOptions::NumDisparities). Its compute() is the "bare SGBM" of the
// benchmark: the speckle filter and the left-right check run inside it.
cv::Ptr<cv::StereoSGBM> MakeSgbm(const DisparityOptions& options, int num_disparities);

// Disparity of the left image of a rectified 8-bit grey pair, in pixels, in
// the left image geometry, 1/16 px resolution (SGBM's parabola fit), NaN where
// invalid: no match in the search range, failed uniqueness or left-right
// check, speckle, or the left border without a right counterpart. Throws
// alper::Error naming `what` when the images are empty, of different sizes or
// not 8-bit grey.
cv::Mat1f ComputeDisparity(const cv::Mat& left, const cv::Mat& right,
                           const DisparityOptions& options, int num_disparities,
                           const std::string& what = "stereo pair");

// Converts SGBM's CV_16S output (16 × disparity) to float pixels with NaN.
cv::Mat1f DisparityToFloat(const cv::Mat& disparity16, int min_disparity = 0);

// Vertical offset between matched features of a pair, px: the median |Δv|
// of cross-checked ORB matches. A rectified pair gives well under 1 px.
struct RectificationCheck {
  int matches = 0;                 // cross-checked matches used
  double median_abs_dv_px = 0;     // px
};
RectificationCheck MeasureVerticalOffset(const cv::Mat1b& left, const cv::Mat1b& right);

// Throws alper::Error naming `what` when the median vertical offset of
// matches exceeds `max_dv_px` (a pair given as rectified that is not).
// Pairs with fewer than 20 matches are not judged.
RectificationCheck RequireRectified(const cv::Mat1b& left, const cv::Mat1b& right,
                                    double max_dv_px, const std::string& what);

}  // namespace alper::stereo
