#include "alper/localizers/tpt/operator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::tpt {
namespace {

double DistanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                         const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

// Corners of the orthoimage around the camera (local maxima of the smaller
// eigenvalue of the gradient tensor) whose ground point (DTM) is in range,
// inside the image, unoccluded and contrasted there; most salient first.
std::vector<VisibleGround> FindGround(const Dataset& dataset, int frame, const OperatorOptions& o,
                                      const cv::Mat1f& depth) {
  const Georef& g = dataset.ortho_info().georef;
  const CameraModel& cam = dataset.calib().camera;
  const Pose3 world_from_camera = dataset.WorldFromCamera(frame, dataset.poses()[frame].world_from_rover);
  const Pose3 camera_from_world = world_from_camera.Inverse();
  const Eigen::Vector2d eye = world_from_camera.translation.head<2>();
  const Eigen::Vector2d c = g.WorldToPixel(eye.x(), eye.y());
  const int r = static_cast<int>(std::ceil(o.max_range_m / g.resolution_m)) + 4;
  cv::Rect roi(static_cast<int>(c.x()) - r, static_cast<int>(c.y()) - r, 2 * r + 1, 2 * r + 1);
  roi &= cv::Rect(0, 0, g.width, g.height);
  std::vector<VisibleGround> out;
  if (roi.width < 8 || roi.height < 8) return out;
  cv::Mat1f ortho;
  dataset.LoadOrtho()(roi).convertTo(ortho, CV_32F, 255.0 / 65535.0);
  cv::Mat1f strength;
  cv::cornerMinEigenVal(ortho, strength, 5, 3);
  // cornerMinEigenVal sums over the block the products of Sobel derivatives
  // scaled by 1 / (4 * block): 4 times the mean squared gradient (DN²/px²).
  strength /= 4.0f;
  cv::Mat1f dilated;
  cv::dilate(strength, dilated, cv::Mat::ones(5, 5, CV_8U));
  const Raster dtm = dataset.LoadDtm();
  const cv::Mat1b left = dataset.LoadLeft(frame);
  const int h = 10;
  for (int y = 2; y < roi.height - 2; ++y)
    for (int x = 2; x < roi.width - 2; ++x) {
      const float s = strength(y, x);
      if (s < o.min_ground_saliency || s < dilated(y, x)) continue;
      const Eigen::Vector2d xy = g.PixelToWorld(roi.x + x, roi.y + y);
      const double range = (xy - eye).norm();
      if (range < o.min_range_m || range > o.max_range_m) continue;
      const float z = dtm.SampleBilinear(xy.x(), xy.y());
      if (!std::isfinite(z)) continue;
      const Eigen::Vector3d p = camera_from_world * Eigen::Vector3d(xy.x(), xy.y(), z);
      if (p.z() <= 0.1) continue;
      const Eigen::Vector2d px = cam.Project(p);
      if (px.x() < o.image_margin_px || px.y() < o.image_margin_px ||
          px.x() > cam.width - 1 - o.image_margin_px || px.y() > cam.height - 1 - o.image_margin_px)
        continue;
      const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
      const float seen = depth(v, u);
      if (!std::isfinite(seen) || std::abs(seen - p.z()) > o.occlusion_tolerance_m + 0.02 * p.z()) continue;
      const cv::Rect win = cv::Rect(u - h, v - h, 2 * h + 1, 2 * h + 1) & cv::Rect(0, 0, left.cols, left.rows);
      cv::Scalar mean, sd;
      cv::meanStdDev(left(win), mean, sd);
      if (sd[0] < o.min_ground_contrast) continue;
      out.push_back({kGroundIdBase + static_cast<long long>(roi.y + y) * g.width + roi.x + x, xy, px, s});
    }
  std::sort(out.begin(), out.end(), [](const VisibleGround& a, const VisibleGround& b) {
    return a.saliency != b.saliency ? a.saliency > b.saliency : a.id < b.id;
  });
  return out;
}

}  // namespace

OperatorCandidates FindOperatorCandidates(const Dataset& dataset, int frame,
                                          const OperatorOptions& o) {
  o.Check();
  if (frame < 0 || frame >= dataset.frame_count())
    throw Error(dataset.dir() + ": frame " + std::to_string(frame) + " out of range");
  OperatorCandidates out;
  out.frame = frame;
  // Distinct rocks: the biggest first, none within min_separation_m of a kept one.
  std::vector<Rock> rocks;
  for (const Rock& r : dataset.rocks())
    if (r.diameter_m >= o.min_diameter_m) rocks.push_back(r);
  std::sort(rocks.begin(), rocks.end(), [](const Rock& a, const Rock& b) {
    return a.diameter_m != b.diameter_m ? a.diameter_m > b.diameter_m : a.id < b.id;
  });
  std::vector<Rock> distinct;
  for (const Rock& r : rocks) {
    bool near = false;
    for (const Rock& k : distinct)
      near |= std::hypot(r.x - k.x, r.y - k.y) < o.min_separation_m + 0.5 * (r.diameter_m + k.diameter_m);
    if (!near) distinct.push_back(r);
  }

  const CameraModel& cam = dataset.calib().camera;
  const Pose3 world_from_camera =
      dataset.WorldFromCamera(frame, dataset.poses()[frame].world_from_rover);
  const Pose3 camera_from_world = world_from_camera.Inverse();
  const cv::Mat1f depth = dataset.LoadDepth(frame);
  std::vector<bool> is_tie(distinct.size(), false);
  for (size_t i = 0; i < distinct.size(); ++i) {
    const Rock& r = distinct[i];
    const Eigen::Vector3d centre(r.x, r.y, r.z + 0.5 * r.height_m);
    const Eigen::Vector3d p = camera_from_world * centre;
    if (p.z() <= 0.1) continue;
    const double range = (centre - world_from_camera.translation).head<2>().norm();
    if (range < o.min_range_m || range > o.max_range_m) continue;
    const Eigen::Vector2d px = cam.Project(p);
    if (px.x() < o.image_margin_px || px.y() < o.image_margin_px ||
        px.x() > cam.width - 1 - o.image_margin_px || px.y() > cam.height - 1 - o.image_margin_px)
      continue;
    const double size_px = cam.fx * r.diameter_m / p.z();
    if (size_px < o.min_size_px) continue;
    // The depth seen at the centre's pixel is the rock's: not nearer than its
    // front (something in front hides it), not beyond its centre (the ray
    // misses it).
    const float seen = depth(static_cast<int>(std::lround(px.y())), static_cast<int>(std::lround(px.x())));
    if (!std::isfinite(seen)) continue;
    if (seen < p.z() - 0.6 * r.diameter_m - o.occlusion_tolerance_m ||
        seen > p.z() + o.occlusion_tolerance_m)
      continue;
    out.tie_candidates.push_back({r, px, range, size_px});
    is_tie[i] = true;
  }

  if (o.max_ground_points > 0) out.ground_candidates = FindGround(dataset, frame, o, depth);

  // Orbital landmarks along the planned path, in the order the rover meets them.
  const auto& poses = dataset.poses();
  std::vector<Eigen::Vector2d> path;
  std::vector<double> along{0.0};
  for (int f = frame; f < dataset.frame_count(); ++f) {
    path.push_back(poses[f].world_from_rover.translation.head<2>());
    if (path.size() > 1) along.push_back(along.back() + (path.back() - path[path.size() - 2]).norm());
  }
  std::vector<std::pair<double, Rock>> orbital;
  for (size_t i = 0; i < distinct.size(); ++i) {
    if (is_tie[i]) continue;
    const Eigen::Vector2d p(distinct[i].x, distinct[i].y);
    double best = std::numeric_limits<double>::infinity(), at = 0;
    for (size_t k = 0; k < path.size(); ++k) {
      const Eigen::Vector2d& b = k + 1 < path.size() ? path[k + 1] : path[k];
      const double d = DistanceToSegment(p, path[k], b);
      if (d < best) {
        best = d;
        at = along[k];
      }
    }
    if (best <= o.corridor_m) orbital.push_back({at, distinct[i]});
  }
  std::stable_sort(orbital.begin(), orbital.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [at, r] : orbital) out.orbital_candidates.push_back(r);
  return out;
}

TiePointSet SimulateOperator(const OperatorCandidates& c, double orbital_resolution_m,
                             const OperatorOptions& o, const OperatorNoise& noise, Rng& rng) {
  o.Check();
  if (!(noise.feature_noise_px >= 0) || !(noise.orbital_noise_px >= 0))
    throw Error("SimulateOperator: noise levels must be >= 0");
  const double sigma_orbital_m = noise.orbital_noise_px * orbital_resolution_m;
  const double stated_sigma_m = std::max(sigma_orbital_m, 0.25 * orbital_resolution_m);
  const double stated_sigma_px = std::max(noise.feature_noise_px, 1.0);
  // Draw in a fixed order: the first pick, then the clicks of every chosen
  // tie-point, then the orbital landmarks', whatever the counts.
  const size_t n_cand = c.tie_candidates.size();
  const size_t first = n_cand ? static_cast<size_t>(rng.UniformInt(n_cand)) : 0;
  std::vector<size_t> chosen;
  std::vector<double> min_d(n_cand, std::numeric_limits<double>::infinity());
  size_t next = first;
  while (chosen.size() < std::min<size_t>(o.num_tie_points, n_cand)) {
    chosen.push_back(next);
    const Rock& a = c.tie_candidates[next].rock;
    double best = -1;
    for (size_t i = 0; i < n_cand; ++i) {
      const Rock& b = c.tie_candidates[i].rock;
      min_d[i] = std::min(min_d[i], std::hypot(a.x - b.x, a.y - b.y));
      if (std::find(chosen.begin(), chosen.end(), i) == chosen.end() && min_d[i] > best) {
        best = min_d[i];
        next = i;
      }
    }
  }
  TiePointSet set;
  std::vector<long long> tie_ids;
  for (size_t i : chosen) {
    const VisibleRock& v = c.tie_candidates[i];
    TiePoint p;
    p.id = v.rock.id;
    p.has_feature = true;
    p.frame = c.frame;
    p.pixel = v.pixel + noise.feature_noise_px * Eigen::Vector2d(rng.Normal(), rng.Normal());
    p.sigma_px = stated_sigma_px;
    p.point_in_world = Eigen::Vector2d(v.rock.x, v.rock.y) +
                       sigma_orbital_m * Eigen::Vector2d(rng.Normal(), rng.Normal());
    p.sigma_m = stated_sigma_m;
    set.points.push_back(p);
    tie_ids.push_back(p.id);
  }
  // Too few rocks: the most salient ground points, apart from the chosen.
  std::vector<Eigen::Vector2d> taken;
  for (size_t i : chosen) taken.emplace_back(c.tie_candidates[i].rock.x, c.tie_candidates[i].rock.y);
  int ground = 0;
  for (const VisibleGround& v : c.ground_candidates) {
    if (static_cast<int>(taken.size()) >= o.num_tie_points || ground >= o.max_ground_points) break;
    bool near = false;
    for (const auto& t : taken) near |= (t - v.point_in_world).norm() < o.ground_separation_m;
    if (near) continue;
    taken.push_back(v.point_in_world);
    ++ground;
    TiePoint p;
    p.id = v.id;
    p.has_feature = true;
    p.frame = c.frame;
    p.pixel = v.pixel + noise.feature_noise_px * Eigen::Vector2d(rng.Normal(), rng.Normal());
    p.sigma_px = stated_sigma_px;
    p.point_in_world = v.point_in_world + sigma_orbital_m * Eigen::Vector2d(rng.Normal(), rng.Normal());
    p.sigma_m = stated_sigma_m;
    set.points.push_back(p);
  }
  // The tie-point candidates not chosen are orbital landmarks too (in view
  // already: the first ones local feature creation can pair).
  std::vector<Rock> orbital;
  for (size_t i = 0; i < n_cand; ++i)
    if (std::find(chosen.begin(), chosen.end(), i) == chosen.end())
      orbital.push_back(c.tie_candidates[i].rock);
  for (const Rock& r : c.orbital_candidates) orbital.push_back(r);
  if (static_cast<int>(orbital.size()) > o.max_orbital_landmarks)
    orbital.resize(o.max_orbital_landmarks);
  for (const Rock& r : orbital) {
    TiePoint p;
    p.id = r.id;
    p.point_in_world =
        Eigen::Vector2d(r.x, r.y) + sigma_orbital_m * Eigen::Vector2d(rng.Normal(), rng.Normal());
    p.sigma_m = stated_sigma_m;
    set.points.push_back(p);
  }
  return set;
}

}  // namespace alper::tpt
