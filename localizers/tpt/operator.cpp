#include "localizers/tpt/operator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace alper::tpt {
namespace {

double DistanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                         const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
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
