#include "alper/localizers/tpt/frame.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>
#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/stats.h"
#include "alper/stereo/products.h"

namespace alper::tpt {

std::vector<cv::Mat1b> BuildPyramid(const cv::Mat1b& image, int levels) {
  if (image.empty()) throw Error("BuildPyramid: empty image");
  std::vector<cv::Mat1b> out{image};
  for (int k = 1; k < levels; ++k) {
    cv::Mat1b down;
    cv::pyrDown(out.back(), down);
    out.push_back(down);
  }
  return out;
}

TptFrame LoadTptFrame(const Dataset& dataset, int frame, const TptOptions& options) {
  if (frame < 0 || frame >= dataset.frame_count())
    throw Error(dataset.dir() + ": frame " + std::to_string(frame) + " out of range 0.." +
                std::to_string(dataset.frame_count() - 1));
  TptFrame f;
  f.frame = frame;
  f.camera = dataset.calib().camera;
  const Pose3 level_from_rover = stereo::LevelFromRover(dataset.poses()[frame].world_from_rover);
  f.level_from_camera = level_from_rover * dataset.Ptu(frame).rover_from_camera;
  cv::Mat1b left;
  if (stereo::IsCached(dataset, options.stereo, frame)) {
    // Only the disparity is needed: read it alone rather than every product.
    left = dataset.LoadLeft(frame);
    f.disparity = ReadExr(stereo::FrameCacheDir(dataset, options.stereo, frame) + "/disparity.exr");
  } else {
    stereo::FrameProducts p = stereo::LoadOrCompute(dataset, frame, options.stereo);
    left = p.left;
    f.disparity = p.disparity;
  }
  if (f.disparity.size() != left.size())
    throw Error(dataset.dir() + ": frame " + std::to_string(frame) +
                ": the cached disparity's size differs from the left image's");
  f.pyramid = BuildPyramid(left, options.tracker.pyramid_levels);
  return f;
}

double MedianDisparity(const cv::Mat1f& disparity, const Eigen::Vector2d& pixel, int r) {
  const int u0 = static_cast<int>(std::lround(pixel.x()));
  const int v0 = static_cast<int>(std::lround(pixel.y()));
  float values[256];
  int n = 0, total = 0;
  r = std::min(r, 7);
  for (int v = v0 - r; v <= v0 + r; ++v)
    for (int u = u0 - r; u <= u0 + r; ++u) {
      ++total;
      if (u < 0 || v < 0 || u >= disparity.cols || v >= disparity.rows) continue;
      const float d = disparity(v, u);
      if (std::isfinite(d) && d > 0) values[n++] = d;
    }
  if (2 * n < total || n == 0) return NAN;
  std::nth_element(values, values + n / 2, values + n);
  return values[n / 2];
}

namespace {

// The window's points: level frame, their pixel (row * side + col of the
// window) and depth.
struct WindowPoints {
  std::vector<Eigen::Vector3d> pts;
  std::vector<int> where;
  std::vector<double> depths;
};

WindowPoints PointsAround(const TptFrame& frame, int u0, int v0, int w, double min_depth_m, double max_depth_m) {
  const CameraModel& c = frame.camera;
  const int side = 2 * w + 1;
  WindowPoints out;
  out.pts.reserve(side * side);
  for (int v = v0 - w; v <= v0 + w; ++v)
    for (int u = u0 - w; u <= u0 + w; ++u) {
      if (u < 0 || v < 0 || u >= frame.disparity.cols || v >= frame.disparity.rows) continue;
      const float d = frame.disparity(v, u);
      if (!(d > 0) || !std::isfinite(d)) continue;
      const double z = c.fx * c.baseline_m / d;
      if (z < min_depth_m || z > max_depth_m) continue;
      out.pts.push_back(frame.level_from_camera * c.Unproject(u, v, z));
      out.where.push_back((v - v0 + w) * side + (u - u0 + w));
      out.depths.push_back(z);
    }
  return out;
}

// A point's height above the plane z = a + b x + c y.
inline double HeightAbove(const Eigen::Vector3d& plane, const Eigen::Vector3d& p) {
  return p.z() - (plane(0) + plane(1) * p.x() + plane(2) * p.y());
}

// Ground plane z = a + b x + c y: the lowest well-supported plane. A
// deterministic RANSAC over point triples (slopes up to max_slope): support
// is the points within half min_protrusion_m of it, minus twice the points
// clearly below it (the ground is the lowest surface), then least squares
// on the support.
Eigen::Vector3d FitGroundPlane(const std::vector<Eigen::Vector3d>& pts, const MeasureOptions& o) {
  const double band = 0.5 * o.min_protrusion_m;
  Eigen::Vector3d plane(Quantile([&] {
    std::vector<double> z;
    for (const auto& p : pts) z.push_back(p.z());
    return z;
  }(), 0.2), 0, 0);
  const size_t n = pts.size();
  // Subsample for scoring: at most ~300 points.
  const size_t stride = std::max<size_t>(1, n / 300);
  auto score = [&](const Eigen::Vector3d& pl) {
    int s = 0;
    for (size_t i = 0; i < n; i += stride) {
      const double h = pts[i].z() - (pl(0) + pl(1) * pts[i].x() + pl(2) * pts[i].y());
      if (std::abs(h) < band) s += 1;
      else if (h < -2 * band) s -= 2;
    }
    return s;
  };
  int best = score(plane);
  uint64_t state = 0x9E3779B97F4A7C15ull;  // fixed: the same planes every call
  for (int it = 0; it < 48; ++it) {
    size_t idx[3];
    for (auto& k : idx) {
      state ^= state << 13;
      state ^= state >> 7;
      state ^= state << 17;
      k = static_cast<size_t>(state % n);
    }
    Eigen::Matrix3d a;
    Eigen::Vector3d b;
    for (int r = 0; r < 3; ++r) {
      a.row(r) << 1, pts[idx[r]].x(), pts[idx[r]].y();
      b(r) = pts[idx[r]].z();
    }
    if (std::abs(a.determinant()) < 1e-6) continue;
    const Eigen::Vector3d pl = a.partialPivLu().solve(b);
    if (!pl.allFinite() || std::hypot(pl(1), pl(2)) > o.max_slope) continue;
    const int s = score(pl);
    if (s > best) {
      best = s;
      plane = pl;
    }
  }
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  int m_in = 0;
  for (const auto& p : pts) {
    if (std::abs(HeightAbove(plane, p)) >= band) continue;
    const Eigen::Vector3d a(1, p.x(), p.y());
    ata += a * a.transpose();
    atb += a * p.z();
    ++m_in;
  }
  if (m_in >= 10) {
    const Eigen::Vector3d sol = ata.ldlt().solve(atb);
    if (sol.allFinite() && std::hypot(sol(1), sol(2)) <= o.max_slope) plane = sol;
  }
  return plane;
}

// The blobs of window points above the ground: the label image, and per
// label its points, highest point and closeness score; the rocks (big and
// high enough) by score, at most max_hypotheses.
struct RockBlobs {
  cv::Mat1i labels;
  std::vector<double> max_h;
  struct Blob {
    int label;
    double score;
  };
  std::vector<Blob> blobs;
};

RockBlobs FindRockBlobs(const WindowPoints& wp, const std::vector<int>& point_at, int w, const Eigen::Vector3d& plane,
                        const MeasureOptions& o, int max_hypotheses, const Eigen::Vector3d* expected,
                        double expected_sigma_m) {
  auto height = [&](const Eigen::Vector3d& p) { return HeightAbove(plane, p); };
  const int side = 2 * w + 1;
  RockBlobs rb;
  cv::Mat1b mask = cv::Mat1b::zeros(side, side);
  for (size_t i = 0; i < wp.pts.size(); ++i)
    if (height(wp.pts[i]) > o.min_protrusion_m) mask(wp.where[i] / side, wp.where[i] % side) = 255;
  const int n_labels = cv::connectedComponents(mask, rb.labels, 8, CV_32S);
  std::vector<int> count(n_labels, 0);
  rb.max_h.assign(n_labels, 0);
  std::vector<Eigen::Vector2d> sum_xy(n_labels, Eigen::Vector2d::Zero());
  std::vector<double> min_d2(n_labels, 1e18);  // px², nearest pixel of a blob to the centre
  for (int r = 0; r < side; ++r)
    for (int col = 0; col < side; ++col) {
      const int l = rb.labels(r, col);
      if (l == 0) continue;
      ++count[l];
      rb.max_h[l] = std::max(rb.max_h[l], height(wp.pts[point_at[r * side + col]]));
      sum_xy[l] += wp.pts[point_at[r * side + col]].head<2>();
      min_d2[l] = std::min(min_d2[l], static_cast<double>((r - w) * (r - w) + (col - w) * (col - w)));
    }
  const double sigma = o.closeness_sigma_px;
  for (int l = 1; l < n_labels; ++l) {
    if (count[l] < o.min_rock_points || rb.max_h[l] < o.min_rock_height_m) continue;
    // The rock the pixel is on or nearest to (in the image), or the one
    // nearest to where the tracked landmark is expected (on the ground).
    double score;
    if (expected) {
      const double d2 = (sum_xy[l] / count[l] - expected->head<2>()).squaredNorm();
      score = std::exp(-0.5 * d2 / (expected_sigma_m * expected_sigma_m));
    } else {
      score = std::exp(-0.5 * min_d2[l] / (sigma * sigma));
    }
    rb.blobs.push_back({l, score * (1 + 1e-9 * count[l])});  // ties: the bigger blob
  }
  std::sort(rb.blobs.begin(), rb.blobs.end(), [](const RockBlobs::Blob& x, const RockBlobs::Blob& y) {
    return x.score != y.score ? x.score > y.score : x.label < y.label;
  });
  if (static_cast<int>(rb.blobs.size()) > max_hypotheses) rb.blobs.resize(max_hypotheses);
  return rb;
}

// The stereo error of a level-frame point at its depth (σ_px across, σ_d
// along the ray), on the ground plane.
Eigen::Matrix2d StereoCovarianceXy(const TptFrame& frame, const Eigen::Vector3d& point_in_level, double sigma_px,
                                   double sigma_disparity_px, double min_depth_m) {
  const CameraModel& c = frame.camera;
  const Eigen::Vector3d p_c = frame.level_from_camera.Inverse() * point_in_level;
  const double z = std::max(p_c.z(), min_depth_m);
  const double d = c.fx * c.baseline_m / z;
  Eigen::Matrix3d j;
  j.col(0) = Eigen::Vector3d(z / c.fx, 0, 0);
  j.col(1) = Eigen::Vector3d(0, z / c.fy, 0);
  j.col(2) = -p_c / d;
  const Eigen::Vector3d sig(sigma_px, sigma_px, sigma_disparity_px);
  const Eigen::Matrix3d cov_c = j * sig.cwiseAbs2().asDiagonal() * j.transpose();
  const Eigen::Matrix3d r = frame.level_from_camera.rotation.toRotationMatrix();
  return (r * cov_c * r.transpose()).topLeftCorner<2, 2>();
}

}  // namespace

std::vector<LandmarkMeasurement> MeasureLandmarkHypotheses(
    const TptFrame& frame, const Eigen::Vector2d& pixel, const MeasureOptions& o, double sigma_px,
    double min_depth_m, double max_depth_m, int max_hypotheses, const Eigen::Vector3d* expected,
    double expected_sigma_m) {
  std::vector<LandmarkMeasurement> out;
  LandmarkMeasurement m;
  const int u0 = static_cast<int>(std::lround(pixel.x()));
  const int v0 = static_cast<int>(std::lround(pixel.y()));
  const int w = o.window_px;
  const int side = 2 * w + 1;
  const WindowPoints wp = PointsAround(frame, u0, v0, w, min_depth_m, max_depth_m);
  const std::vector<Eigen::Vector3d>& pts = wp.pts;
  m.points = static_cast<int>(pts.size());
  if (4 * m.points < side * side || m.points < 3) {
    m.reason = "no disparity around the feature (" + std::to_string(m.points) + " of " +
               std::to_string(side * side) + " px)";
    out.push_back(m);
    return out;
  }
  m.depth_m = Quantile(wp.depths, 0.5);
  const Eigen::Vector3d plane = FitGroundPlane(pts, o);
  auto height = [&](const Eigen::Vector3d& p) { return HeightAbove(plane, p); };
  std::vector<int> point_at(side * side, -1);
  for (size_t i = 0; i < pts.size(); ++i) point_at[wp.where[i]] = static_cast<int>(i);
  const RockBlobs rb = FindRockBlobs(wp, point_at, w, plane, o, max_hypotheses, expected, expected_sigma_m);

  const Eigen::Vector3d eye = frame.level_from_camera.translation;
  auto finish = [&](LandmarkMeasurement h) {
    h.covariance_xy = StereoCovarianceXy(frame, h.point_in_level, sigma_px, o.sigma_disparity_px, min_depth_m);
    h.valid = true;
    out.push_back(h);
  };
  for (const RockBlobs::Blob& blob : rb.blobs) {
    LandmarkMeasurement h = m;
    h.on_rock = true;
    h.score = blob.score;
    // The rock's top: its points at least top_fraction of its height up
    // (a rock's top is over its centre; its visible face is not).
    std::vector<Eigen::Vector3d> rock;
    const double top = std::max(o.min_protrusion_m, o.top_fraction * rb.max_h[blob.label]);
    for (int r = 0; r < side; ++r)
      for (int col = 0; col < side; ++col)
        if (rb.labels(r, col) == blob.label) {
          const Eigen::Vector3d& p = pts[point_at[r * side + col]];
          if (height(p) >= top) rock.push_back(p);
        }
    h.rock_points = static_cast<int>(rock.size());
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : rock) centroid += p;
    centroid /= rock.size();
    Eigen::Vector2d ray = (centroid - eye).head<2>();
    if (ray.norm() > 1e-6 && o.centre_push > 0) {
      ray.normalize();
      const Eigen::Vector2d across(-ray.y(), ray.x());
      std::vector<double> lateral;
      for (const auto& p : rock) lateral.push_back(across.dot(p.head<2>()));
      const double half = 0.5 * (Quantile(lateral, 0.9) - Quantile(lateral, 0.1));
      centroid.head<2>() += o.centre_push * half * ray;
    }
    h.point_in_level = centroid;
    finish(h);
  }
  // No rock: the window's median point.
  std::vector<double> xs, ys, zs;
  for (const auto& p : pts) {
    xs.push_back(p.x());
    ys.push_back(p.y());
    zs.push_back(p.z());
  }
  LandmarkMeasurement h = m;
  h.on_rock = false;
  h.score = 0;
  h.point_in_level = {Quantile(xs, 0.5), Quantile(ys, 0.5), Quantile(zs, 0.5)};
  finish(h);
  return out;
}

LandmarkMeasurement MeasureLandmark(const TptFrame& frame, const Eigen::Vector2d& pixel,
                                    const MeasureOptions& o, double sigma_px, double min_depth_m,
                                    double max_depth_m, const Eigen::Vector3d* expected,
                                    double expected_sigma_m) {
  const auto all = MeasureLandmarkHypotheses(frame, pixel, o, sigma_px, min_depth_m, max_depth_m,
                                             1, expected, expected_sigma_m);
  return all.front();
}

bool ProjectLevelPoint(const TptFrame& frame, const Eigen::Vector3d& point_in_level,
                       Eigen::Vector2d* pixel, double* depth_m) {
  const Eigen::Vector3d p = frame.level_from_camera.Inverse() * point_in_level;
  if (p.z() <= 1e-3) return false;
  *pixel = frame.camera.Project(p);
  *depth_m = p.z();
  return true;
}

}  // namespace alper::tpt
