#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/stereo/options.h"

namespace alper::stereo {

// 3D points of the valid disparities of one left image, in one frame F (the
// frame of `frame_from_camera`: camera, rover R, level rover L or world W).
struct PointCloud {
  std::vector<Eigen::Vector3f> points;  // m, in F
  std::vector<int> pixels;              // row * width + col of each point in the left image
  float max_depth_m = 0;                // depth limit applied (σZ bound), m
};

// Depth of a disparity, m: Z = f·B/d.
inline double DepthFromDisparity(double disparity_px, const CameraModel& camera) {
  return camera.fx * camera.baseline_m / disparity_px;
}
// The stereo depth error model σZ = Z²·σd/(f·B), m.
inline double DepthSigma(double depth_m, double sigma_disparity_px, const CameraModel& camera) {
  return depth_m * depth_m * sigma_disparity_px / (camera.fx * camera.baseline_m);
}

// Triangulates every finite disparity (pixel centres on integer coordinates)
// whose depth is in [min_depth_m, MaxDepth] and maps it by frame_from_camera.
PointCloud DisparityToCloud(const cv::Mat1f& disparity, const CameraModel& camera,
                            const Pose3& frame_from_camera, const CloudOptions& options);

}  // namespace alper::stereo
