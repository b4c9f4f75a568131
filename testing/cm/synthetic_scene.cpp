#include "alper/testing/cm/synthetic_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::cm::synthetic {
namespace {

// -- the generator's size-frequency law (generator/alper_gen/rocks.py) ------

double GolombekQ(double k) { return 1.79 + 0.152 / k; }

double NumberDensity(double k, double dmin, double dmax) {
  const int n = 2000;
  const double q = GolombekQ(k), h = (dmax - dmin) / n;
  double s = 0;
  for (int i = 0; i <= n; ++i) {
    const double d = dmin + i * h;
    const double f = 4 * k * q / M_PI * std::exp(-q * d) / (d * d);
    s += (i == 0 || i == n) ? 0.5 * f : f;
  }
  return s * h;
}

double AbundanceForDensity(double lam, double dmin, double dmax) {
  double lo = 1e-7, hi = 0.9;
  for (int i = 0; i < 80; ++i) {
    const double mid = std::sqrt(lo * hi);
    if (NumberDensity(mid, dmin, dmax) < lam)
      lo = mid;
    else
      hi = mid;
  }
  return std::sqrt(lo * hi);
}

// Inverse-CDF sampler of the pdf ~ exp(-q D) / D^2 on [dmin, dmax].
class DiameterSampler {
 public:
  DiameterSampler(double q, double dmin, double dmax) {
    const int n = 2048;
    d_.resize(n);
    cdf_.assign(n, 0.0);
    for (int i = 0; i < n; ++i) d_[i] = dmin * std::pow(dmax / dmin, i / double(n - 1));
    auto pdf = [&](double d) { return std::exp(-q * d) / (d * d); };
    for (int i = 1; i < n; ++i)
      cdf_[i] = cdf_[i - 1] + 0.5 * (pdf(d_[i]) + pdf(d_[i - 1])) * (d_[i] - d_[i - 1]);
    for (auto& c : cdf_) c /= cdf_.back();
  }
  double Draw(Rng& rng) const {
    const double u = rng.Uniform();
    const auto it = std::upper_bound(cdf_.begin(), cdf_.end(), u);
    const size_t i = std::min<size_t>(std::max<ptrdiff_t>(1, it - cdf_.begin()), cdf_.size() - 1);
    const double f = (u - cdf_[i - 1]) / std::max(1e-300, cdf_[i] - cdf_[i - 1]);
    return d_[i - 1] + f * (d_[i] - d_[i - 1]);
  }

 private:
  std::vector<double> d_, cdf_;
};

int Poisson(Rng& rng, double mean) {
  if (mean <= 0) return 0;
  if (mean > 50) return std::max(0, static_cast<int>(std::lround(rng.Normal(mean, std::sqrt(mean)))));
  const double l = std::exp(-mean);
  int k = 0;
  double p = 1.0;
  do {
    ++k;
    p *= rng.Uniform();
  } while (p > l);
  return k - 1;
}

// Minimum distance queries to a point set (the path).
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector2d>& pts, double cell) : cell_(cell), pts_(pts) {
    for (size_t i = 0; i < pts.size(); ++i) map_[Key(pts[i])].push_back(static_cast<int>(i));
  }
  double MinDistance(double x, double y, double radius) const {
    double best = std::numeric_limits<double>::infinity();
    const int i0 = static_cast<int>(std::floor((x - radius) / cell_)),
              i1 = static_cast<int>(std::floor((x + radius) / cell_));
    const int j0 = static_cast<int>(std::floor((y - radius) / cell_)),
              j1 = static_cast<int>(std::floor((y + radius) / cell_));
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) {
        const auto it = map_.find(Pack(i, j));
        if (it == map_.end()) continue;
        for (int k : it->second) best = std::min(best, std::hypot(pts_[k].x() - x, pts_[k].y() - y));
      }
    return best;
  }

 private:
  static int64_t Pack(int i, int j) {
    return static_cast<int64_t>((static_cast<uint64_t>(static_cast<uint32_t>(i)) << 32) | static_cast<uint32_t>(j));
  }
  int64_t Key(const Eigen::Vector2d& p) const {
    return Pack(static_cast<int>(std::floor(p.x() / cell_)), static_cast<int>(std::floor(p.y() / cell_)));
  }
  double cell_;
  std::vector<Eigen::Vector2d> pts_;
  std::unordered_map<int64_t, std::vector<int>> map_;
};

// Non-overlap of placed discs.
class DiscGrid {
 public:
  explicit DiscGrid(double cell) : cell_(cell) {}
  bool Free(double x, double y, double r, double gap) const {
    const double reach = r + rmax_ + gap;
    const int i0 = static_cast<int>(std::floor((x - reach) / cell_)),
              i1 = static_cast<int>(std::floor((x + reach) / cell_));
    const int j0 = static_cast<int>(std::floor((y - reach) / cell_)),
              j1 = static_cast<int>(std::floor((y + reach) / cell_));
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) {
        const auto it = map_.find(Pack(i, j));
        if (it == map_.end()) continue;
        for (const auto& d : it->second)
          if (std::hypot(d.x() - x, d.y() - y) < d.z() + r + gap) return false;
      }
    return true;
  }
  void Add(double x, double y, double r) {
    map_[Pack(static_cast<int>(std::floor(x / cell_)), static_cast<int>(std::floor(y / cell_)))]
        .push_back({x, y, r});
    rmax_ = std::max(rmax_, r);
  }

 private:
  static int64_t Pack(int i, int j) {
    return static_cast<int64_t>((static_cast<uint64_t>(static_cast<uint32_t>(i)) << 32) | static_cast<uint32_t>(j));
  }
  double cell_, rmax_ = 0;
  std::unordered_map<int64_t, std::vector<Eigen::Vector3d>> map_;
};

}  // namespace

// -- terrain -----------------------------------------------------------------

Terrain::Terrain(const TerrainOptions& o, uint64_t seed) {
  Rng rng = Rng::ForStream(seed, 0x7e77a1);
  auto octaves = [&](double amplitude_rms, double wavelength, int n_oct, int per_oct) {
    if (amplitude_rms <= 0) return;
    std::vector<Wave> w;
    double a = 1.0, l = wavelength, sum2 = 0;
    for (int k = 0; k < n_oct; ++k, a *= 0.5, l *= 0.5)
      for (int m = 0; m < per_oct; ++m) {
        const double dir = rng.Uniform(0, 2 * M_PI), kk = 2 * M_PI / l;
        w.push_back({kk * std::cos(dir), kk * std::sin(dir), rng.Uniform(0, 2 * M_PI), a});
        sum2 += 0.5 * a * a;
      }
    const double s = amplitude_rms / std::sqrt(sum2);
    for (auto& x : w) x.amplitude *= s;
    waves_.insert(waves_.end(), w.begin(), w.end());
  };
  octaves(o.relief_amplitude_m, o.relief_wavelength_m, 3, 2);
  octaves(o.micro_amplitude_m, o.micro_wavelength_m, 3, 2);
}

double Terrain::Height(double x, double y) const {
  double h = 0;
  for (const auto& w : waves_) h += w.amplitude * std::cos(w.kx * x + w.ky * y + w.phase);
  return h;
}

double Bump::Profile(double px, double py) const {
  const double dx = px - x, dy = py - y, r = Radius();
  if (dx * dx + dy * dy >= r * r) return 0;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double u = (c * dx + s * dy) / r, v = (-s * dx + c * dy) * elongation / r;
  const double rho2 = u * u + v * v;
  return rho2 >= 1 ? 0 : height_m * std::sqrt(1 - rho2);
}

std::vector<int> Scene::BumpsNear(double x, double y, double radius) const {
  std::vector<int> out;
  const int i0 = std::max(0, static_cast<int>(std::floor((x - radius - hash_x0) / hash_cell_m)));
  const int i1 = std::min(hash_n - 1, static_cast<int>(std::floor((x + radius - hash_x0) / hash_cell_m)));
  const int j0 = std::max(0, static_cast<int>(std::floor((y - radius - hash_y0) / hash_cell_m)));
  const int j1 = std::min(hash_n - 1, static_cast<int>(std::floor((y + radius - hash_y0) / hash_cell_m)));
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      for (int k : hash[j * hash_n + i])
        if (std::hypot(bumps[k].x - x, bumps[k].y - y) <= radius) out.push_back(k);
  return out;
}

double Scene::SurfaceHeight(double x, double y) const {
  double h = 0;
  for (int k : BumpsNear(x, y, 1.5)) h = std::max(h, bumps[k].Profile(x, y));
  return terrain.Height(x, y) + h;
}

Scene MakeScene(const SceneOptions& o) {
  if (!(o.size_m > 2 * o.trajectory.margin_m))
    throw Error("synthetic::MakeScene: size_m must exceed twice trajectory.margin_m, got " +
                std::to_string(o.size_m));
  if (!(o.rocks.mean_rock_distance_m > 0))
    throw Error("synthetic::MakeScene: rocks.mean_rock_distance_m must be > 0");
  Scene s;
  s.options = o;
  s.terrain = Terrain(o.terrain, o.seed);
  const double half = 0.5 * o.size_m;
  const auto& t = o.trajectory;

  // Trajectory: heading changes every turn_every_m, linearly blended,
  // centred on the site; retried until it stays inside the margin.
  Rng rng_path = Rng::ForStream(o.seed, 0x9a7);
  std::vector<Eigen::Vector2d> path;
  std::vector<double> path_heading;
  const double ds = 0.05;
  bool placed = false;
  for (int attempt = 0; attempt < 500 && !placed; ++attempt) {
    path.clear();
    path_heading.clear();
    const int nknots = static_cast<int>(std::ceil(t.length_m / t.turn_every_m)) + 2;
    std::vector<double> knots(nknots);
    knots[0] = rng_path.Uniform(0, 2 * M_PI);
    for (int k = 1; k < nknots; ++k)
      knots[k] = knots[k - 1] + DegToRad(rng_path.Uniform(-t.max_turn_deg, t.max_turn_deg));
    Eigen::Vector2d p(0, 0);
    const int n = static_cast<int>(std::round(t.length_m / ds));
    for (int i = 0; i <= n; ++i) {
      const double sdist = i * ds, u = sdist / t.turn_every_m;
      const int k = static_cast<int>(std::floor(u));
      const double f = u - k;
      // Hold the heading for the first half of a segment, turn in the second.
      const double g = f < 0.5 ? 0.0 : (f - 0.5) / 0.5;
      const double h = knots[k] + g * (knots[k + 1] - knots[k]);
      path.push_back(p);
      path_heading.push_back(h);
      p += ds * Eigen::Vector2d(std::cos(h), std::sin(h));
    }
    Eigen::Vector2d mn = path[0], mx = path[0];
    for (const auto& q : path) {
      mn = mn.cwiseMin(q);
      mx = mx.cwiseMax(q);
    }
    const Eigen::Vector2d centre = 0.5 * (mn + mx);
    for (auto& q : path) q -= centre;
    placed = (mx - mn).maxCoeff() <= 2 * (half - t.margin_m);
  }
  if (!placed)
    throw Error("synthetic::MakeScene: could not fit a " + std::to_string(t.length_m) +
                " m trajectory inside the site; enlarge size_m");
  const int nframes = static_cast<int>(std::floor(t.length_m / t.step_m + 1e-9)) + 1;
  for (int f = 0; f < nframes; ++f) {
    const double sdist = f * t.step_m;
    const size_t i = std::min(path.size() - 1, static_cast<size_t>(std::lround(sdist / ds)));
    const double z = s.terrain.Height(path[i].x(), path[i].y());
    s.poses.push_back(Pose3(QuaternionFromRpy(0, 0, path_heading[i]),
                            Eigen::Vector3d(path[i].x(), path[i].y(), z)));
    s.distance_m.push_back(sdist);
  }

  // Rocks: boulders, main population, gravel, each placed big first without
  // overlap, as the generator does.
  std::vector<Eigen::Vector2d> path_pts;
  for (size_t i = 0; i < path.size(); i += 5) path_pts.push_back(path[i]);
  const PointGrid path_grid(path_pts, 2.0);
  const auto& r = o.rocks;
  const double area = o.size_m * o.size_m;
  const double lam = (r.paper_like ? 1.0 : 0.25) / (r.mean_rock_distance_m * r.mean_rock_distance_m);
  const double k = AbundanceForDensity(lam, r.diameter_min_m, r.diameter_max_m);
  const double q = GolombekQ(k);
  DiscGrid discs(1.0);

  auto place = [&](Rng& rng, std::vector<double> diam, int kind, double clearance, double gap,
                   bool corridor_only, int max_tries) {
    std::sort(diam.begin(), diam.end(), std::greater<double>());
    Eigen::Vector2d lo(-half, -half), hi(half, half);
    if (corridor_only) {
      Eigen::Vector2d mn = path[0], mx = path[0];
      for (const auto& p : path) {
        mn = mn.cwiseMin(p);
        mx = mx.cwiseMax(p);
      }
      lo = (mn.array() - r.gravel_corridor_m).max(-half);
      hi = (mx.array() + r.gravel_corridor_m).min(half);
    }
    for (double d : diam) {
      const double rad = 0.5 * d;
      for (int tr = 0; tr < max_tries; ++tr) {
        const double x = rng.Uniform(lo.x(), hi.x()), y = rng.Uniform(lo.y(), hi.y());
        if (corridor_only && path_grid.MinDistance(x, y, r.gravel_corridor_m) > r.gravel_corridor_m) continue;
        if (clearance > 0 && path_grid.MinDistance(x, y, clearance + rad) <= clearance + rad) continue;
        if (!discs.Free(x, y, rad, gap)) continue;
        discs.Add(x, y, rad);
        Bump b;
        b.x = x;
        b.y = y;
        b.diameter_m = d;
        b.kind = kind;
        b.yaw = rng.Uniform(0, M_PI);
        b.elongation = rng.Uniform(1.0, kind == 0 ? 1.3 : r.elongation_max);
        b.height_m = d * rng.Uniform(r.height_ratio_min, r.height_ratio_max);
        b.base_z = s.terrain.Height(x, y);
        s.bumps.push_back(b);
        break;
      }
    }
  };

  Rng rng_b = Rng::ForStream(o.seed, 0xb0);
  {
    const DiameterSampler sampler(q, r.boulder_diameter_min_m, r.boulder_diameter_max_m);
    std::vector<double> d(Poisson(rng_b, r.boulders_per_ha * area / 1e4));
    for (auto& x : d) x = sampler.Draw(rng_b);
    place(rng_b, d, 2, r.boulder_clearance_m, 0.05, false, 60);
  }
  Rng rng_m = Rng::ForStream(o.seed, 0x3a1);
  {
    const DiameterSampler sampler(q, r.diameter_min_m, r.diameter_max_m);
    std::vector<double> d(static_cast<size_t>(std::lround(lam * area)));
    for (auto& x : d) x = r.paper_like ? rng_m.Uniform(r.diameter_min_m, r.diameter_max_m) : sampler.Draw(rng_m);
    place(rng_m, d, 1, r.path_clearance_m, 0.02, false, 60);
  }
  Rng rng_g = Rng::ForStream(o.seed, 0x94a);
  if (r.gravel_per_m2 > 0 && r.gravel_render_min_m < r.gravel_diameter_max_m) {
    // Corridor area by sampling, as the generator.
    Eigen::Vector2d mn = path[0], mx = path[0];
    for (const auto& p : path) {
      mn = mn.cwiseMin(p);
      mx = mx.cwiseMax(p);
    }
    const Eigen::Vector2d lo = (mn.array() - r.gravel_corridor_m).max(-half);
    const Eigen::Vector2d hi = (mx.array() + r.gravel_corridor_m).min(half);
    int inside = 0;
    for (int i = 0; i < 2000; ++i)
      if (path_grid.MinDistance(rng_g.Uniform(lo.x(), hi.x()), rng_g.Uniform(lo.y(), hi.y()),
                                r.gravel_corridor_m) <= r.gravel_corridor_m)
        ++inside;
    const double g_area = inside / 2000.0 * (hi - lo).prod();
    const double frac = NumberDensity(k, std::max(r.gravel_render_min_m, r.gravel_diameter_min_m),
                                      r.gravel_diameter_max_m) /
                        NumberDensity(k, r.gravel_diameter_min_m, r.gravel_diameter_max_m);
    const DiameterSampler sampler(q, std::max(r.gravel_render_min_m, r.gravel_diameter_min_m),
                                  r.gravel_diameter_max_m);
    std::vector<double> d(Poisson(rng_g, r.gravel_per_m2 * g_area * frac));
    for (auto& x : d) x = sampler.Draw(rng_g);
    place(rng_g, d, 0, 0.0, 0.005, true, 32);
  }

  long long id = 1;
  for (const auto& b : s.bumps)
    if (b.kind >= 1) s.catalogue.push_back({id++, b.x, b.y, b.base_z, b.diameter_m, b.height_m});

  s.hash_n = static_cast<int>(std::ceil(o.size_m / s.hash_cell_m));
  s.hash_x0 = s.hash_y0 = -half;
  s.hash.assign(static_cast<size_t>(s.hash_n) * s.hash_n, {});
  for (size_t i = 0; i < s.bumps.size(); ++i) {
    const int ci = std::clamp(static_cast<int>(std::floor((s.bumps[i].x + half) / s.hash_cell_m)), 0, s.hash_n - 1);
    const int cj = std::clamp(static_cast<int>(std::floor((s.bumps[i].y + half) / s.hash_cell_m)), 0, s.hash_n - 1);
    s.hash[cj * s.hash_n + ci].push_back(static_cast<int>(i));
  }
  return s;
}

// -- local DEM ---------------------------------------------------------------

Raster RenderDem(const Scene& scene, const Pose3& world_from_rover, const DemOptions& o, Rng& rng) {
  const double res = o.resolution_m;
  const int w = static_cast<int>(std::lround((o.x_max_m - o.x_min_m) / res));
  const int h = static_cast<int>(std::lround(2 * o.y_half_width_m / res));
  if (w <= 0 || h <= 0) throw Error("synthetic::RenderDem: empty DEM extent");
  Raster dem(Georef{o.x_min_m, o.y_half_width_m, res, w, h}, std::numeric_limits<float>::quiet_NaN());
  const Pose2 p2 = world_from_rover.ToPose2();
  const double zr = world_from_rover.translation.z();
  const double cy = std::cos(p2.yaw), sy = std::sin(p2.yaw);
  auto to_world = [&](double x, double y) {
    return Eigen::Vector2d(p2.x + cy * x - sy * y, p2.y + sy * x + cy * y);
  };

  // Surface: terrain, then bumps (in L).
  cv::Mat1d surf(h, w);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector2d p = to_world(o.x_min_m + (c + 0.5) * res, o.y_half_width_m - (r + 0.5) * res);
      surf(r, c) = scene.terrain.Height(p.x(), p.y()) - zr;
    }
  const Eigen::Vector2d centre = to_world(0.5 * (o.x_min_m + o.x_max_m), 0);
  const double reach = std::hypot(0.5 * (o.x_max_m - o.x_min_m), o.y_half_width_m) + 1.5;
  std::vector<Bump> local;
  for (int k : scene.BumpsNear(centre.x(), centre.y(), reach)) {
    Bump b = scene.bumps[k];
    const double dx = b.x - p2.x, dy = b.y - p2.y;
    b.x = cy * dx + sy * dy;
    b.y = -sy * dx + cy * dy;
    b.yaw -= p2.yaw;
    b.base_z -= zr;
    local.push_back(b);
  }
  for (const auto& b : local) {
    const double rad = b.Radius();
    const int c0 = std::max(0, static_cast<int>(std::floor((b.x - rad - o.x_min_m) / res)));
    const int c1 = std::min(w - 1, static_cast<int>(std::ceil((b.x + rad - o.x_min_m) / res)));
    const int r0 = std::max(0, static_cast<int>(std::floor((o.y_half_width_m - b.y - rad) / res)));
    const int r1 = std::min(h - 1, static_cast<int>(std::ceil((o.y_half_width_m - b.y + rad) / res)));
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const double hb = b.Profile(o.x_min_m + (c + 0.5) * res, o.y_half_width_m - (r + 0.5) * res);
        if (hb > 0) surf(r, c) = std::max(surf(r, c), b.base_z + hb);
      }
  }

  // Field of view and range of the left camera.
  const double tilt = DegToRad(o.tilt_deg);
  const Eigen::Vector3d cam(o.mast_x_m, 0, o.mast_height_m);
  const Eigen::Vector3d fwd(std::cos(tilt), 0, std::sin(tilt)), right(0, -1, 0);
  const Eigen::Vector3d down = fwd.cross(right);
  const double fx = 0.5 * o.width_px / std::tan(0.5 * DegToRad(o.hfov_deg));
  const double ccx = 0.5 * (o.width_px - 1), ccy = 0.5 * (o.height_px - 1);
  cv::Mat1b valid(h, w, static_cast<uchar>(0));
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector3d p(o.x_min_m + (c + 0.5) * res, o.y_half_width_m - (r + 0.5) * res, surf(r, c));
      const Eigen::Vector3d v = p - cam;
      const double zc = v.dot(fwd);
      if (zc < 0.1 || v.norm() > o.max_range_m) continue;
      const double u = fx * v.dot(right) / zc + ccx, vv = fx * v.dot(down) / zc + ccy;
      if (u < -0.5 || u > o.width_px - 0.5 || vv < -0.5 || vv > o.height_px - 0.5) continue;
      valid(r, c) = 1;
    }

  // Occlusion by bumps: a cell is hidden when the ray from the camera to it
  // passes under a bump's surface.
  for (const auto& b : local) {
    const double rad = b.Radius();
    const Eigen::Vector2d bc(b.x, b.y), cxy(cam.x(), cam.y());
    const double dc = (bc - cxy).norm();
    if (dc < rad + 0.05) continue;
    const double ztop = b.base_z + b.height_m;
    double dfar = ztop < cam.z() - 0.05 ? dc * (cam.z() - b.base_z) / (cam.z() - ztop) : 1e3;
    dfar = std::min(dfar, dc + 30.0);
    const Eigen::Vector2d dir = (bc - cxy) / dc;
    const Eigen::Vector2d far = cxy + dir * (dfar + rad);
    const double far_rad = rad * (dfar + rad) / dc + res;
    const double xlo = std::min(bc.x() - rad, far.x() - far_rad), xhi = std::max(bc.x() + rad, far.x() + far_rad);
    const double ylo = std::min(bc.y() - rad, far.y() - far_rad), yhi = std::max(bc.y() + rad, far.y() + far_rad);
    const int c0 = std::max(0, static_cast<int>(std::floor((xlo - o.x_min_m) / res)));
    const int c1 = std::min(w - 1, static_cast<int>(std::ceil((xhi - o.x_min_m) / res)));
    const int r0 = std::max(0, static_cast<int>(std::floor((o.y_half_width_m - yhi) / res)));
    const int r1 = std::min(h - 1, static_cast<int>(std::ceil((o.y_half_width_m - ylo) / res)));
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        if (!valid(r, c)) continue;
        const Eigen::Vector3d p(o.x_min_m + (c + 0.5) * res, o.y_half_width_m - (r + 0.5) * res, surf(r, c));
        const Eigen::Vector2d d = p.head<2>() - cxy;
        const double len = d.norm();
        if (len < dc - rad) continue;
        const double tc = (bc - cxy).dot(d) / (len * len);
        const double e = (cxy + tc * d - bc).norm();
        if (e >= rad) continue;
        const double dt = std::sqrt(rad * rad - e * e) / len;
        const double ta = std::max(0.0, tc - dt), tb = std::min(tc + dt, 1.0 - 0.7 * res / len);
        if (tb <= ta) continue;
        for (int k = 0; k < 7; ++k) {
          const double tt = ta + (tb - ta) * (k + 0.5) / 7.0;
          const Eigen::Vector3d qp = cam + tt * (p - cam);
          if (b.base_z + b.Profile(qp.x(), qp.y()) > qp.z() + 0.002) {
            valid(r, c) = 0;
            break;
          }
        }
      }
  }

  // Stereo noise: correlated over ~3 cells, sigma growing with range^2,
  // projected on the vertical; dropouts in blocks.
  cv::Mat1f white(h, w);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) white(r, c) = static_cast<float>(rng.Normal());
  cv::Mat1f corr;
  cv::blur(white, corr, cv::Size(3, 3), cv::Point(-1, -1), cv::BORDER_REFLECT);
  const int blk = std::max(1, static_cast<int>(std::lround(o.dropout_block_m / res)));
  const int bw = (w + blk - 1) / blk, bh = (h + blk - 1) / blk;
  std::vector<uchar> dropped(static_cast<size_t>(bw) * bh, 0);
  for (int j = 0; j < bh; ++j)
    for (int i = 0; i < bw; ++i) {
      const double x = o.x_min_m + (i + 0.5) * blk * res, y = o.y_half_width_m - (j + 0.5) * blk * res;
      const double range = std::hypot(x - cam.x(), y);
      dropped[j * bw + i] = rng.Uniform() < o.dropout_probability + o.dropout_per_m * range;
    }
  const double k_range = o.disparity_sigma_px / (fx * o.baseline_m);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      if (!valid(r, c) || dropped[(r / blk) * bw + c / blk]) continue;
      const Eigen::Vector3d p(o.x_min_m + (c + 0.5) * res, o.y_half_width_m - (r + 0.5) * res, surf(r, c));
      const double range = (p - cam).norm();
      const double sigma = k_range * range * range * (cam.z() - p.z()) / range + o.noise_floor_m;
      dem.data(r, c) = static_cast<float>(p.z() + 3.0 * corr(r, c) * sigma);
    }
  return dem;
}

// -- orbital orthoimage --------------------------------------------------------

cv::Mat1w RenderOrtho(const Scene& scene, const Georef& g, const OrthoOptions& o, Rng& rng) {
  if (std::abs(g.resolution_m - o.resolution_m) > 1e-9)
    throw Error("synthetic::RenderOrtho: georef resolution must equal options.resolution_m");
  const int os = std::max(1, o.oversample);
  const int W = g.width * os, H = g.height * os;
  const double rh = g.resolution_m / os;
  const double el = DegToRad(o.sun_elevation_deg), az = DegToRad(o.sun_azimuth_deg);
  const Eigen::Vector3d sun(std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el));
  auto px = [&](int c) { return g.x0 + (c + 0.5) * rh; };
  auto py = [&](int r) { return g.y0 - (r + 0.5) * rh; };

  cv::Mat1d z(H, W), albedo(H, W);
  cv::Mat1b shadow(H, W, static_cast<uchar>(0));
  // Albedo variation of the soil: a few waves of metres down to ~30 cm.
  Terrain albedo_field(TerrainOptions{0.5, 6.0, 0.15, 0.8}, scene.options.seed ^ 0xa1be);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      z(r, c) = scene.terrain.Height(px(c), py(r));
      albedo(r, c) = o.soil_albedo * std::clamp(1.0 + o.soil_albedo_variation * albedo_field.Height(px(c), py(r)), 0.3, 2.0);
    }
  const double cx = 0.5 * (g.x0 + g.x1()), cyy = 0.5 * (g.y0 + g.y1());
  const std::vector<int> near =
      scene.BumpsNear(cx, cyy, std::hypot(g.x1() - g.x0, g.y0 - g.y1()) * 0.5 + 2.0);
  const Eigen::Vector2d sun_xy = Eigen::Vector2d(sun.x(), sun.y()).normalized();
  const double tan_el = std::tan(el);
  for (int k : near) {
    const Bump& b = scene.bumps[k];
    const double rad = b.Radius();
    const double tint = 1.0 + o.rock_albedo_variation * (((k * 2654435761u) % 1000) / 500.0 - 1.0);
    const double len = b.height_m / std::max(tan_el, 1e-3);
    const double xlo = std::min(b.x - rad, b.x - sun_xy.x() * len - rad), xhi = std::max(b.x + rad, b.x - sun_xy.x() * len + rad);
    const double ylo = std::min(b.y - rad, b.y - sun_xy.y() * len - rad), yhi = std::max(b.y + rad, b.y - sun_xy.y() * len + rad);
    const int c0 = std::max(0, static_cast<int>(std::floor((xlo - g.x0) / rh)));
    const int c1 = std::min(W - 1, static_cast<int>(std::ceil((xhi - g.x0) / rh)));
    const int r0 = std::max(0, static_cast<int>(std::floor((g.y0 - yhi) / rh)));
    const int r1 = std::min(H - 1, static_cast<int>(std::ceil((g.y0 - ylo) / rh)));
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const double hb = b.Profile(px(c), py(r));
        if (hb > 0) {
          z(r, c) = std::max(z(r, c), b.base_z + hb);
          albedo(r, c) = o.rock_albedo * tint;
        }
      }
  }
  // Cast shadows of the bumps (terrain self-shadowing is negligible on the
  // gentle relief): march from each pixel towards the sun over the bump.
  for (int k : near) {
    const Bump& b = scene.bumps[k];
    const double rad = b.Radius();
    const double len = b.height_m / std::max(tan_el, 1e-3);
    const double xlo = std::min(b.x - rad, b.x - sun_xy.x() * len - rad), xhi = std::max(b.x + rad, b.x - sun_xy.x() * len + rad);
    const double ylo = std::min(b.y - rad, b.y - sun_xy.y() * len - rad), yhi = std::max(b.y + rad, b.y - sun_xy.y() * len + rad);
    const int c0 = std::max(0, static_cast<int>(std::floor((xlo - g.x0) / rh)));
    const int c1 = std::min(W - 1, static_cast<int>(std::ceil((xhi - g.x0) / rh)));
    const int r0 = std::max(0, static_cast<int>(std::floor((g.y0 - yhi) / rh)));
    const int r1 = std::min(H - 1, static_cast<int>(std::ceil((g.y0 - ylo) / rh)));
    const int steps = static_cast<int>(std::ceil((len + 2 * rad) / rh)) + 1;
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        if (shadow(r, c)) continue;
        const double x = px(c), y = py(r), z0 = z(r, c);
        for (int s = 1; s <= steps; ++s) {
          const double qx = x + sun_xy.x() * s * rh, qy = y + sun_xy.y() * s * rh;
          const double hb = b.Profile(qx, qy);
          if (hb > 0 && b.base_z + hb > z0 + s * rh * tan_el + 1e-3) {
            shadow(r, c) = 1;
            break;
          }
        }
      }
  }
  cv::Mat1f radiance(H, W);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const int cl = std::max(0, c - 1), cr = std::min(W - 1, c + 1);
      const int ru = std::max(0, r - 1), rd = std::min(H - 1, r + 1);
      const double dzdx = (z(r, cr) - z(r, cl)) / ((cr - cl) * rh);
      const double dzdy = (z(ru, c) - z(rd, c)) / ((rd - ru) * rh);  // row up = north = +y
      const Eigen::Vector3d n = Eigen::Vector3d(-dzdx, -dzdy, 1).normalized();
      const double direct = shadow(r, c) ? 0.0 : std::max(0.0, n.dot(sun));
      radiance(r, c) = static_cast<float>(o.gain_dn * albedo(r, c) * (direct + o.ambient_fraction));
    }
  if (o.blur_sigma_px > 0)
    cv::GaussianBlur(radiance, radiance, cv::Size(0, 0), o.blur_sigma_px * os, 0, cv::BORDER_REFLECT);
  cv::Mat1f small;
  cv::resize(radiance, small, cv::Size(g.width, g.height), 0, 0, cv::INTER_AREA);
  cv::Mat1w out(g.height, g.width);
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c)
      out(r, c) = static_cast<uint16_t>(std::clamp(std::lround(small(r, c) + rng.Normal(0, o.noise_sigma_dn)), 0L, 65535L));
  return out;
}

}  // namespace alper::cm::synthetic
