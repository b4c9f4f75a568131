#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/localizers/tpt/options.h"

namespace alper::tpt {

// What the board segment sees of one acquisition, noise-free and shared by
// every run: the left image (as a pyramid), its disparity, and the left
// camera in the level rover frame L (IMU attitude).
struct TptFrame {
  int frame = -1;
  CameraModel camera;
  Pose3 level_from_camera;          // left camera (OpenCV) in L
  std::vector<cv::Mat1b> pyramid;   // [0] the left image, [k] = pyrDown of [k-1]
  cv::Mat1f disparity;              // px, left geometry, NaN = invalid
};

// Image pyramid: `levels` images, [0] = `image`. A level-k pixel (u, v) is
// the level-0 point (2^k u, 2^k v).
std::vector<cv::Mat1b> BuildPyramid(const cv::Mat1b& image, int levels);

// The disparity source of TPT, the one place to swap it: the stereo module's
// per-frame cache (DIR/derived/stereo/<key>-<inputs>/NNNNNN/disparity.exr), computed
// and cached by stereo::LoadOrCompute when missing.
TptFrame LoadTptFrame(const Dataset& dataset, int frame, const TptOptions& options);

// Median of the finite disparities in the (2r+1)² window around the pixel;
// NaN when fewer than half of them are finite.
double MedianDisparity(const cv::Mat1f& disparity, const Eigen::Vector2d& pixel, int radius_px);

// A local landmark measured around a feature's pixel (MeasureOptions).
struct LandmarkMeasurement {
  bool valid = false;
  std::string reason;            // why not, when !valid
  bool on_rock = false;          // the window held a protruding blob
  int points = 0;                // valid disparities in the window
  int rock_points = 0;           // of which above the ground level
  Eigen::Vector3d point_in_level = Eigen::Vector3d::Zero();  // m, L
  Eigen::Matrix2d covariance_xy = Eigen::Matrix2d::Zero();   // m², stereo error (first order)
  double depth_m = 0;            // median camera depth of the window (m), the template's range
  double score = 0;              // closeness weight of the rock (0 without one)
};

// With `expected_in_level` (a tracked landmark's predicted position), blobs
// are weighted by their horizontal distance to it (σ expected_sigma_m)
// instead of their distance to the pixel, so that the same rock is measured
// again when another one enters the window.
LandmarkMeasurement MeasureLandmark(const TptFrame& frame, const Eigen::Vector2d& pixel,
                                    const MeasureOptions& options, double sigma_px,
                                    double min_depth_m, double max_depth_m,
                                    const Eigen::Vector3d* expected_in_level = nullptr,
                                    double expected_sigma_m = 0.3);

// Every reading of the window, best first: up to `max_hypotheses` rocks by
// closeness, then the no-rock reading (the median point). One invalid
// measurement when the window has too few disparities.
std::vector<LandmarkMeasurement> MeasureLandmarkHypotheses(
    const TptFrame& frame, const Eigen::Vector2d& pixel, const MeasureOptions& options,
    double sigma_px, double min_depth_m, double max_depth_m, int max_hypotheses,
    const Eigen::Vector3d* expected_in_level = nullptr, double expected_sigma_m = 0.3);

// Pixel and camera depth of a point of L; false when behind the camera.
bool ProjectLevelPoint(const TptFrame& frame, const Eigen::Vector3d& point_in_level,
                       Eigen::Vector2d* pixel, double* depth_m);

}  // namespace alper::tpt
