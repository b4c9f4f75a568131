#include "alper/stereo/cloud.h"

#include <cmath>
#include <limits>

#include "alper/core/error.h"

namespace alper::stereo {

PointCloud DisparityToCloud(const cv::Mat1f& disparity, const CameraModel& camera,
                            const Pose3& frame_from_camera, const CloudOptions& options) {
  options.Check();
  if (disparity.cols != camera.width || disparity.rows != camera.height)
    throw Error("disparity is " + std::to_string(disparity.cols) + "x" +
                std::to_string(disparity.rows) + " px, the camera " +
                std::to_string(camera.width) + "x" + std::to_string(camera.height));
  PointCloud cloud;
  const double fb = camera.fx * camera.baseline_m;
  const double max_depth = options.MaxDepth(camera.fx, camera.baseline_m);
  cloud.max_depth_m = static_cast<float>(max_depth);
  // Depth in [min, max]  <=>  disparity in [fB/max, fB/min].
  const float d_min = static_cast<float>(fb / max_depth);
  const float d_max = options.min_depth_m > 0 ? static_cast<float>(fb / options.min_depth_m)
                                              : std::numeric_limits<float>::infinity();
  const Eigen::Matrix3f r = frame_from_camera.rotation.toRotationMatrix().cast<float>();
  const Eigen::Vector3f t = frame_from_camera.translation.cast<float>();
  const float inv_fx = static_cast<float>(1.0 / camera.fx);
  const float inv_fy = static_cast<float>(1.0 / camera.fy);
  const float cx = static_cast<float>(camera.cx), cy = static_cast<float>(camera.cy);
  const float fbf = static_cast<float>(fb);
  // Count first, so that the arrays are allocated once at their final size.
  size_t n = 0;
  for (int v = 0; v < disparity.rows; ++v) {
    const float* row = disparity[v];
    for (int u = 0; u < disparity.cols; ++u) n += row[u] >= d_min && row[u] <= d_max;
  }
  cloud.points.resize(n);
  cloud.pixels.resize(n);
  Eigen::Vector3f* out = cloud.points.data();
  int* pix = cloud.pixels.data();
  const Eigen::Vector3f rx = r.col(0) * inv_fx;
  for (int v = 0; v < disparity.rows; ++v) {
    const float* row = disparity[v];
    const float y_per_z = (v - cy) * inv_fy;
    // Per-row constants: p = z · (r · ((u - cx)/fx, (v - cy)/fy, 1)) + t.
    const Eigen::Vector3f ray_base = r.col(1) * y_per_z + r.col(2) - rx * cx;
    for (int u = 0; u < disparity.cols; ++u) {
      const float d = row[u];
      if (!(d >= d_min && d <= d_max)) continue;  // also drops NaN
      const float z = fbf / d;
      *out++ = (ray_base + rx * static_cast<float>(u)) * z + t;
      *pix++ = v * disparity.cols + u;
    }
  }
  return cloud;
}

}  // namespace alper::stereo
