#include "alper/stereo/pair.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/file_util.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/stereo/disparity.h"

namespace alper::stereo {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

std::vector<double> NumberArray(const nlohmann::json& j, const std::string& key,
                                const std::string& source, size_t min_n, size_t max_n) {
  const nlohmann::json* v = JsonFind(j, key);
  if (v == nullptr) throw Error(source + ": missing key '" + key + "'");
  std::vector<double> out;
  auto bad = [&] {
    return Error(source + ": key '" + key + "' must be an array of " +
                 (min_n == max_n ? std::to_string(min_n) : std::to_string(min_n) + " to " +
                                                               std::to_string(max_n)) +
                 " numbers (rows flattened or nested), got " + v->dump());
  };
  if (!v->is_array()) throw bad();
  for (const auto& e : *v) {
    if (e.is_array()) {
      for (const auto& x : e) {
        if (!x.is_number()) throw bad();
        out.push_back(x.get<double>());
      }
    } else if (e.is_number()) {
      out.push_back(e.get<double>());
    } else {
      throw bad();
    }
  }
  if (out.size() < min_n || out.size() > max_n) throw bad();
  for (double x : out)
    if (!std::isfinite(x)) throw bad();
  return out;
}

cv::Matx33d Mat3(const nlohmann::json& j, const std::string& key, const std::string& source) {
  const auto v = NumberArray(j, key, source, 9, 9);
  cv::Matx33d m;
  for (int i = 0; i < 9; ++i) m.val[i] = v[i];
  return m;
}

void Positive(double v, const std::string& key, const std::string& source) {
  if (!(v > 0) || !std::isfinite(v))
    throw Error(source + ": key '" + key + "' must be a positive number, got " + std::to_string(v));
}

}  // namespace

PairCalibration ReadPairCalibration(const std::string& path) {
  const nlohmann::json j = LoadJsonFile(path);
  PairCalibration c;
  c.rectified = JsonGet<bool>(j, "rectified", path);
  c.width = JsonGetOr<int>(j, "width", path, 0);
  c.height = JsonGetOr<int>(j, "height", path, 0);
  if (c.width < 0 || c.height < 0) throw Error(path + ": width and height must be positive");
  if (c.rectified) {
    c.fx = JsonGet<double>(j, "fx", path);
    c.fy = JsonGet<double>(j, "fy", path);
    c.cx = JsonGet<double>(j, "cx", path);
    c.cy = JsonGet<double>(j, "cy", path);
    c.baseline_m = JsonGet<double>(j, "baseline_m", path);
    Positive(c.fx, "fx", path);
    Positive(c.fy, "fy", path);
    Positive(c.baseline_m, "baseline_m", path);
  } else {
    for (const char* cam : {"left", "right"}) {
      const std::string k = std::string(cam) + ".K";
      const cv::Matx33d K = Mat3(j, k, path);
      if (!(K(0, 0) > 0 && K(1, 1) > 0) || K(2, 2) != 1 || K(1, 0) != 0 || K(2, 0) != 0 ||
          K(2, 1) != 0)
        throw Error(path + ": key '" + k +
                    "' must be a camera matrix [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0");
      const auto d = NumberArray(j, std::string(cam) + ".distortion", path, 4, 14);
      cv::Mat dist(1, static_cast<int>(d.size()), CV_64F);
      for (size_t i = 0; i < d.size(); ++i) dist.at<double>(0, static_cast<int>(i)) = d[i];
      if (std::string(cam) == "left") c.k_left = K, c.distortion_left = dist;
      else c.k_right = K, c.distortion_right = dist;
    }
    c.r_right_from_left = Mat3(j, "R", path);
    const cv::Matx33d should_be_i = c.r_right_from_left.t() * c.r_right_from_left;
    if (cv::norm(should_be_i - cv::Matx33d::eye()) > 1e-6 || cv::determinant(c.r_right_from_left) < 0)
      throw Error(path + ": key 'R' must be a rotation matrix (orthonormal, det +1)");
    const auto t = NumberArray(j, "T", path, 3, 3);
    c.t_right_from_left = {t[0], t[1], t[2]};
    if (!(cv::norm(c.t_right_from_left) > 0)) throw Error(path + ": key 'T' must not be zero");
  }
  if (JsonFind(j, "rover_from_camera")) {
    const auto m = NumberArray(j, "rover_from_camera", path, 16, 16);
    Eigen::Matrix4d mat;
    for (int i = 0; i < 16; ++i) mat(i / 4, i % 4) = m[i];
    const Eigen::Matrix3d r = mat.topLeftCorner<3, 3>();
    if ((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 || r.determinant() < 0)
      throw Error(path + ": key 'rover_from_camera' must hold a rotation in its top-left 3x3");
    c.rover_from_camera = Pose3::FromMatrix(mat);
  }
  return c;
}

RectifiedPair PreparePair(const cv::Mat1b& left, const cv::Mat1b& right,
                          const PairCalibration& calib, const std::string& what) {
  if (left.empty() || right.empty())
    throw Error(what + ": empty image (" + (left.empty() ? "left" : "right") + ")");
  if (left.size() != right.size())
    throw Error(what + ": left is " + std::to_string(left.cols) + "x" + std::to_string(left.rows) +
                " px but right is " + std::to_string(right.cols) + "x" +
                std::to_string(right.rows) + " px");
  if (calib.width > 0 && (calib.width != left.cols || calib.height != left.rows))
    throw Error(what + ": images are " + std::to_string(left.cols) + "x" +
                std::to_string(left.rows) + " px but the calibration says width " +
                std::to_string(calib.width) + ", height " + std::to_string(calib.height));
  RectifiedPair out;
  CameraModel& cam = out.camera;
  cam.width = left.cols;
  cam.height = left.rows;
  cam.rectified = true;
  if (calib.rectified) {
    out.left = left;
    out.right = right;
    cam.fx = calib.fx;
    cam.fy = calib.fy;
    cam.cx = calib.cx;
    cam.cy = calib.cy;
    cam.baseline_m = calib.baseline_m;
    return out;
  }
  const cv::Size size = left.size();
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(cv::Mat(calib.k_left), calib.distortion_left, cv::Mat(calib.k_right),
                    calib.distortion_right, size, cv::Mat(calib.r_right_from_left),
                    cv::Mat(calib.t_right_from_left), r1, r2, p1, p2, q,
                    cv::CALIB_ZERO_DISPARITY, /*alpha=*/0);
  if (std::abs(p2.at<double>(1, 3)) > std::abs(p2.at<double>(0, 3)))
    throw Error(what + ": the calibration describes a vertical stereo pair (T = " +
                std::to_string(calib.t_right_from_left[0]) + ", " +
                std::to_string(calib.t_right_from_left[1]) + ", " +
                std::to_string(calib.t_right_from_left[2]) + "); only horizontal pairs are supported");
  const double baseline = -p2.at<double>(0, 3) / p2.at<double>(0, 0);
  if (!(baseline > 0))
    throw Error(what + ": the right camera is on the left of the left one (T.x = " +
                std::to_string(calib.t_right_from_left[0]) + " m); swap the images");
  cv::Mat m1x, m1y, m2x, m2y;
  cv::initUndistortRectifyMap(cv::Mat(calib.k_left), calib.distortion_left, r1, p1, size, CV_32FC1,
                              m1x, m1y);
  cv::initUndistortRectifyMap(cv::Mat(calib.k_right), calib.distortion_right, r2, p2, size,
                              CV_32FC1, m2x, m2y);
  cv::remap(left, out.left, m1x, m1y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cv::remap(right, out.right, m2x, m2y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cam.fx = p1.at<double>(0, 0);
  cam.fy = p1.at<double>(1, 1);
  cam.cx = p1.at<double>(0, 2);
  cam.cy = p1.at<double>(1, 2);
  cam.baseline_m = baseline;
  Eigen::Matrix3d rect_from_left;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) rect_from_left(r, c) = r1.at<double>(r, c);
  out.left_from_rectified = Pose3(Eigen::Quaterniond(rect_from_left.transpose()), Eigen::Vector3d::Zero());
  out.was_rectified = true;
  return out;
}

PairProducts ComputePair(const RectifiedPair& pair, const std::optional<Pose3>& rover_from_camera,
                         const StereoOptions& options, const std::string& what) {
  options.Check();
  PairProducts out;
  out.pair = pair;
  const auto t0 = Clock::now();
  const int ndisp = options.disparity.NumDisparities(pair.camera.fx, pair.camera.baseline_m);
  out.disparity = ComputeDisparity(pair.left, pair.right, options.disparity, ndisp, what);
  out.timings.disparity_s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (rover_from_camera) {
    const Pose3 rover_from_rect = *rover_from_camera * pair.left_from_rectified;
    const Eigen::Vector2d center =
        GridCenter(rover_from_rect, Pose3(), options.dem.center_distance_m);
    out.rover = ComputeGround(out.disparity, pair.left, pair.camera, rover_from_rect, center, "R",
                              options, &out.timings);
  }
  return out;
}

void WritePairProducts(const std::string& out_dir, const PairProducts& p,
                       const StereoOptions& options) {
  fs::create_directories(out_dir);
  const fs::path dir(out_dir);
  WriteExr((dir / "disparity.exr").string(), p.disparity);
  if (p.pair.was_rectified) {
    WritePng((dir / "left_rectified.png").string(), p.pair.left);
    WritePng((dir / "right_rectified.png").string(), p.pair.right);
  }
  const CameraModel& c = p.pair.camera;
  nlohmann::json info = {
      {"camera", {{"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy},
                  {"cx", c.cx}, {"cy", c.cy}, {"baseline_m", c.baseline_m}}},
      {"rectified_here", p.pair.was_rectified},
      {"valid_disparities", cv::countNonZero(p.disparity == p.disparity)},
      {"pixels", p.disparity.total()},
      {"options", options.ToJson()},
      {"key", options.Key()},
      {"timings_s", {{"disparity", p.timings.disparity_s}, {"cloud", p.timings.cloud_s},
                     {"dem", p.timings.dem_s}, {"ortho", p.timings.ortho_s}}}};
  if (p.rover) {
    const GroundProducts& g = *p.rover;
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    cv::Mat1f x(p.disparity.size(), kNaN), y(p.disparity.size(), kNaN), z(p.disparity.size(), kNaN);
    for (size_t i = 0; i < g.cloud.points.size(); ++i) {
      const int pix = g.cloud.pixels[i];
      x(pix / x.cols, pix % x.cols) = g.cloud.points[i].x();
      y(pix / x.cols, pix % x.cols) = g.cloud.points[i].y();
      z(pix / x.cols, pix % x.cols) = g.cloud.points[i].z();
    }
    WriteExr((dir / "cloud_R.exr").string(), {{"X", x}, {"Y", y}, {"Z", z}});
    WriteDem((dir / "dem_R").string(), g.dem);
    WriteDem((dir / "dem_R_orbital").string(), g.dem_orbital);
    WriteOrtho((dir / "ortho_R").string(), g.ortho);
    WriteOrtho((dir / "ortho_R_orbital").string(), g.ortho_orbital);
    info["points"] = g.cloud.points.size();
    info["max_depth_m"] = g.cloud.max_depth_m;
    info["dem_valid_cells"] = g.dem.ValidCells();
  }
  SaveJsonFileAtomic((dir / "products.json").string(), info);
}

cv::Mat1b ReadGrayImage(const std::string& path) {
  RequireFile(path);
  if (fs::file_size(path) == 0) throw Error(path + ": empty file");
  cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (img.empty()) throw Error(path + ": not a readable image (unknown format or corrupt data)");
  if (img.type() != CV_8UC1) throw Error(path + ": expected an 8-bit image");
  return img;
}
}  // namespace alper::stereo
