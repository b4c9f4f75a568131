#pragma once

#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/stereo/options.h"
#include "alper/stereo/products.h"

namespace alper::stereo {

// Calibration of one stereo pair (docs/stereo.md, "Pair calibration"): either
// a rectified pinhole pair (fx, fy, cx, cy, baseline_m) or the full model of a
// non-rectified pair (per-camera K and distortion, R and T of the right
// camera), optionally with the left camera's pose in the rover frame.
struct PairCalibration {
  bool rectified = true;
  int width = 0, height = 0;            // px; 0 = not given (taken from the images)
  double fx = 0, fy = 0, cx = 0, cy = 0, baseline_m = 0;  // rectified pair
  cv::Matx33d k_left, k_right;          // non-rectified pair
  cv::Mat distortion_left, distortion_right;  // OpenCV order k1 k2 p1 p2 [k3 ...]
  cv::Matx33d r_right_from_left;        // x_right = R · x_left + T (stereoCalibrate)
  cv::Vec3d t_right_from_left;          // m
  std::optional<Pose3> rover_from_camera;  // left camera (OpenCV) in the rover frame R
};

// Reads a calibration file; errors name the file and the key.
PairCalibration ReadPairCalibration(const std::string& path);

// A rectified pair ready for matching, and its camera.
struct RectifiedPair {
  cv::Mat1b left, right;
  CameraModel camera;       // of the rectified left camera
  Pose3 left_from_rectified;  // rotation of the rectified left camera in the original one
  bool was_rectified = false; // true when this function rectified the pair
};

// Checks sizes and the calibration against the images and rectifies a
// non-rectified pair (cv::stereoRectify, alpha 0, zero-disparity principal
// points). `what` names the pair in errors.
RectifiedPair PreparePair(const cv::Mat1b& left, const cv::Mat1b& right,
                          const PairCalibration& calib, const std::string& what);

// Products of one pair: the disparity, and, when the calibration gives
// rover_from_camera, the cloud, DEMs and orthoimages in the rover frame R.
struct PairProducts {
  RectifiedPair pair;
  cv::Mat1f disparity;                 // px, rectified left geometry, NaN = invalid
  std::optional<GroundProducts> rover; // frame "R"
  StereoTimings timings;
};
PairProducts ComputePair(const RectifiedPair& pair, const std::optional<Pose3>& rover_from_camera,
                         const StereoOptions& options, const std::string& what);

// Writes OUTDIR/disparity.exr, left_rectified.png, products.json and, when
// present, cloud_R.exr (channels X, Y, Z in left image geometry, NaN where
// absent), dem_R*.exr/json, ortho_R*.exr/json. Everything is computed before
// this is called and each file is written atomically.
void WritePairProducts(const std::string& out_dir, const PairProducts& products,
                       const StereoOptions& options);

// Reads an image file (PNG, JPEG, ...) as 8-bit grey (colour is converted);
// throws alper::Error naming the file when it is missing, empty or undecodable.
cv::Mat1b ReadGrayImage(const std::string& path);

}  // namespace alper::stereo
