#include "alper/stereo/ortho.h"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/json_io.h"

namespace alper::stereo {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Bilinear sample of an 8-bit image at (u, v), pixel centres on integers;
// the caller guarantees 0 <= u <= cols-1, 0 <= v <= rows-1.
inline float SampleGray(const cv::Mat1b& img, float u, float v) {
  const int c0 = std::min(static_cast<int>(u), img.cols - 2);
  const int r0 = std::min(static_cast<int>(v), img.rows - 2);
  const float fu = u - c0, fv = v - r0;
  const uchar* a = img[r0];
  const uchar* b = img[r0 + 1];
  return (1 - fv) * ((1 - fu) * a[c0] + fu * a[c0 + 1]) + fv * ((1 - fu) * b[c0] + fu * b[c0 + 1]);
}

}  // namespace

Orthoimage RenderOrtho(const LocalDem& dem, const LocalDem* coarse, const cv::Mat1b& left,
                       const cv::Mat1f& disparity, const CameraModel& camera,
                       const Pose3& frame_from_camera, const CloudOptions& cloud_options) {
  if (left.cols < 2 || left.rows < 2) throw Error("ortho: left image is empty");
  if (disparity.size() != left.size()) throw Error("ortho: disparity and left image differ in size");
  const Georef& g = dem.georef;
  Orthoimage o;
  o.frame = dem.frame;
  o.georef = g;
  o.intensity = cv::Mat1f(g.height, g.width, kNaN);
  o.valid = cv::Mat1b(g.height, g.width, uchar(0));
  const Pose3 camera_from_frame = frame_from_camera.Inverse();
  const Eigen::Matrix3f r = camera_from_frame.rotation.toRotationMatrix().cast<float>();
  const Eigen::Vector3f t = camera_from_frame.translation.cast<float>();
  const float fx = camera.fx, fy = camera.fy, cx = camera.cx, cy = camera.cy;
  const float fb = static_cast<float>(camera.fx * camera.baseline_m);
  const float u_max = left.cols - 1, v_max = left.rows - 1;
  const float min_depth = std::max(1e-3, cloud_options.min_depth_m);
  const float sigma_k = 3.0f * cloud_options.sigma_disparity_px / fb;  // 3σZ = sigma_k · Z²
  const float margin = 2.0f * g.resolution_m;
  const int factor = coarse ? static_cast<int>(std::lround(coarse->georef.resolution_m / g.resolution_m)) : 1;
  for (int row = 0; row < g.height; ++row) {
    const float y = g.y0 - (row + 0.5) * g.resolution_m;
    for (int col = 0; col < g.width; ++col) {
      float z = dem.mean(row, col);
      if (!std::isfinite(z) && coarse) {
        const int cr = row / factor, cc = col / factor;
        if (cr < coarse->mean.rows && cc < coarse->mean.cols) z = coarse->mean(cr, cc);
      }
      if (!std::isfinite(z)) continue;
      const float x = g.x0 + (col + 0.5) * g.resolution_m;
      const Eigen::Vector3f p = r * Eigen::Vector3f(x, y, z) + t;
      if (!(p.z() > min_depth)) continue;
      const float u = fx * p.x() / p.z() + cx, v = fy * p.y() / p.z() + cy;
      if (!(u >= 0 && v >= 0 && u <= u_max && v <= v_max)) continue;
      const float d = disparity(static_cast<int>(v + 0.5f), static_cast<int>(u + 0.5f));
      if (d > 0) {  // NaN (unknown) is not an occlusion
        const float seen = fb / d;
        if (p.z() - seen > sigma_k * p.z() * p.z() + margin) continue;
      }
      o.intensity(row, col) = SampleGray(left, u, v);
      o.valid(row, col) = 255;
    }
  }
  return o;
}

Orthoimage DownsampleOrtho(const Orthoimage& fine, int factor, double min_valid_fraction) {
  if (factor < 1) throw Error("ortho: downsampling factor must be >= 1");
  Orthoimage o;
  o.frame = fine.frame;
  o.georef = fine.georef;
  o.georef.resolution_m = fine.georef.resolution_m * factor;
  o.georef.width = fine.georef.width / factor;
  o.georef.height = fine.georef.height / factor;
  o.intensity = cv::Mat1f(o.georef.height, o.georef.width, kNaN);
  o.valid = cv::Mat1b(o.georef.height, o.georef.width, uchar(0));
  const int need = std::max(1, static_cast<int>(std::ceil(min_valid_fraction * factor * factor - 1e-9)));
  for (int r = 0; r < o.georef.height; ++r)
    for (int c = 0; c < o.georef.width; ++c) {
      double s = 0;
      int k = 0;
      for (int i = 0; i < factor; ++i) {
        const uchar* ok = fine.valid[r * factor + i] + c * factor;
        const float* v = fine.intensity[r * factor + i] + c * factor;
        for (int j = 0; j < factor; ++j)
          if (ok[j]) s += v[j], ++k;
      }
      if (k < need) continue;
      o.intensity(r, c) = static_cast<float>(s / k);
      o.valid(r, c) = 255;
    }
  return o;
}

void WriteOrtho(const std::string& base, const Orthoimage& ortho) {
  cv::Mat1f valid;
  ortho.valid.convertTo(valid, CV_32F, 1.0 / 255.0);
  WriteExr(base + ".exr", {{"intensity", ortho.intensity}, {"valid", valid}});
  nlohmann::json j = GeorefToJson(ortho.georef);
  j["frame"] = ortho.frame;
  j["layers"] = {{"intensity", "grey level of the left image, 0..255, NaN = invalid"},
                 {"valid", "1 valid, 0 invalid"}};
  SaveJsonFileAtomic(base + ".json", j);
}

Orthoimage ReadOrtho(const std::string& base) {
  const std::string json_path = base + ".json", exr = base + ".exr";
  const nlohmann::json j = LoadJsonFile(json_path);
  Orthoimage o;
  o.georef = GeorefFromJson(j, json_path);
  o.frame = JsonGet<std::string>(j, "frame", json_path);
  o.intensity = ReadExr(exr, "intensity");
  cv::Mat1f valid = ReadExr(exr, "valid");
  valid.convertTo(o.valid, CV_8U, 255.0);
  if (o.intensity.cols != o.georef.width || o.intensity.rows != o.georef.height)
    throw Error(exr + ": size differs from " + json_path);
  return o;
}

}  // namespace alper::stereo
