#include "alper/testing/dicor/synthetic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/core/rng.h"

namespace alper::dicor::synth {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Band-limited noise of unit std at feature size `scale_px`: a grid of
// independent normals, one per `scale_px`, interpolated bicubically.
cv::Mat1f SmoothNoise(int rows, int cols, double scale_px, Rng& rng) {
  scale_px = std::max(scale_px, 1.0);
  const int gr = static_cast<int>(std::ceil(rows / scale_px)) + 4;
  const int gc = static_cast<int>(std::ceil(cols / scale_px)) + 4;
  cv::Mat1f grid(gr, gc);
  for (int r = 0; r < gr; ++r)
    for (int c = 0; c < gc; ++c) grid(r, c) = static_cast<float>(rng.Normal());
  cv::Mat1f big;
  cv::resize(grid, big, cv::Size(static_cast<int>(std::lround(gc * scale_px)),
                                 static_cast<int>(std::lround(gr * scale_px))),
             0, 0, cv::INTER_CUBIC);
  const int off = static_cast<int>(std::lround(1.5 * scale_px));
  cv::Mat1f out = big(cv::Rect(off, off, cols, rows)).clone();
  cv::Scalar mean, stddev;
  cv::meanStdDev(out, mean, stddev);
  out = (out - mean[0]) / std::max(stddev[0], 1e-9);
  return out;
}

// Sum of octaves with weights, normalised to unit std.
cv::Mat1f Fractal(int rows, int cols, const std::vector<std::pair<double, double>>& scale_px_weight,
                  Rng& rng) {
  cv::Mat1f sum(rows, cols, 0.f);
  for (const auto& [scale, weight] : scale_px_weight)
    sum += static_cast<float>(weight) * SmoothNoise(rows, cols, scale, rng);
  cv::Scalar mean, stddev;
  cv::meanStdDev(sum, mean, stddev);
  return (sum - mean[0]) / std::max(stddev[0], 1e-9);
}

// Truncated power law of diameters, N(>D) ~ D^-alpha.
double PowerLawDiameter(double d_min, double d_max, double alpha, Rng& rng) {
  const double u = rng.Uniform();
  const double k = 1.0 - std::pow(d_min / d_max, alpha);
  return d_min * std::pow(1.0 - u * k, -1.0 / alpha);
}

// Adds one elliptic rock (cap profile) to heights and albedo.
void AddRock(Terrain& t, double x, double y, double diameter, double height, double albedo_factor,
             Rng& rng) {
  const double res = t.georef.resolution_m;
  const double a = 0.5 * diameter, b = a * rng.Uniform(0.6, 1.0);
  const double theta = rng.Uniform(0, M_PI);
  const double ct = std::cos(theta), st = std::sin(theta);
  const Eigen::Vector2d p = t.georef.WorldToPixel(x, y);
  const int rad = static_cast<int>(std::ceil(a / res)) + 1;
  const int c0 = static_cast<int>(std::lround(p.x())), r0 = static_cast<int>(std::lround(p.y()));
  // The rock sits on the terrain at its centre (partially buried).
  const int cc = std::clamp(c0, 0, t.height.cols - 1), rc = std::clamp(r0, 0, t.height.rows - 1);
  const float base = t.height(rc, cc) - static_cast<float>(0.15 * height);
  const double tilt_x = rng.Normal(0, 0.15), tilt_y = rng.Normal(0, 0.15);
  for (int r = r0 - rad; r <= r0 + rad; ++r) {
    if (r < 0 || r >= t.height.rows) continue;
    for (int c = c0 - rad; c <= c0 + rad; ++c) {
      if (c < 0 || c >= t.height.cols) continue;
      const double dx = (c - p.x()) * res, dy = -(r - p.y()) * res;
      const double u = (ct * dx + st * dy) / a, v = (-st * dx + ct * dy) / b;
      const double rho2 = u * u + v * v;
      if (rho2 >= 1.0) continue;
      const double h = height * std::pow(1.0 - rho2, 0.6) * (1.0 + tilt_x * u + tilt_y * v);
      const float top = base + static_cast<float>(std::max(h, 0.0) + 0.15 * height);
      if (top > t.height(r, c)) {
        t.height(r, c) = top;
        t.albedo(r, c) = std::clamp(static_cast<float>(t.albedo(r, c) * albedo_factor), 0.02f, 0.9f);
        t.rock(r, c) = 255;
      }
    }
  }
}

}  // namespace

Terrain MakeTerrain(const TerrainOptions& o) {
  if (!(o.size_m > 0 && o.resolution_m > 0 && o.rock_spacing_m > 0))
    throw Error("synth::MakeTerrain: size_m, resolution_m and rock_spacing_m must be positive");
  Terrain t;
  const int n = static_cast<int>(std::lround(o.size_m / o.resolution_m));
  t.georef = {-0.5 * o.size_m, 0.5 * o.size_m, o.resolution_m, n, n};
  const double res = o.resolution_m;
  Rng rng(o.seed);
  auto px = [res](double m) { return m / res; };

  // Relief: large-scale undulations plus small-scale roughness (ripples,
  // clods) whose shading is what changes most with the sun.
  t.height = static_cast<float>(o.relief_m) *
             Fractal(n, n, {{px(30), 1.0}, {px(14), 0.6}, {px(6), 0.3}}, rng);
  t.height += static_cast<float>(o.roughness_m) *
              Fractal(n, n, {{px(1.5), 1.0}, {px(0.7), 0.7}, {px(0.3), 0.4}}, rng);

  // Soil albedo: patches at several scales (dust, sand, darker crust).
  cv::Mat1f alb = Fractal(n, n, {{px(16), 1.0}, {px(6), 0.8}, {px(2), 0.6}, {px(0.7), 0.45},
                                 {px(0.25), 0.3}}, rng);
  t.albedo = 0.25f * (1.0f + static_cast<float>(o.albedo_contrast) * alb);
  t.rock = cv::Mat1b(n, n, uchar(0));

  if (o.river_bed) {
    // A meandering channel crossing the site west to east: a 0.3 m deep,
    // 2.5 m wide bed, darker, with slightly brighter banks.
    const double depth = 0.3, half_width = 1.25;
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        const Eigen::Vector2d w = t.georef.PixelToWorld(c, r);
        const double yc = 6.0 * std::sin(2 * M_PI * w.x() / 55.0) + 2.0 * std::sin(2 * M_PI * w.x() / 17.0 + 1.0);
        const double d = std::abs(w.y() - yc);
        if (d < half_width) {
          const double s = std::cos(0.5 * M_PI * d / half_width);
          t.height(r, c) -= static_cast<float>(depth * s * s);
          t.albedo(r, c) *= static_cast<float>(1.0 - o.river_contrast * s);
        } else if (d < 2.2 * half_width) {
          t.albedo(r, c) *= 1.12f;
        }
      }
    }
  }

  // Rocks 0.2-1 m: density 1 / spacing^2; gravel 5-20 cm.
  const double area = o.size_m * o.size_m;
  const int rocks = static_cast<int>(std::lround(area / (o.rock_spacing_m * o.rock_spacing_m)));
  for (int i = 0; i < rocks; ++i) {
    const double d = PowerLawDiameter(0.2, 1.0, 1.8, rng);
    AddRock(t, rng.Uniform(-0.5, 0.5) * o.size_m, rng.Uniform(-0.5, 0.5) * o.size_m, d,
            d * rng.Uniform(0.3, 0.6), rng.Uniform(0.7, 1.45), rng);
  }
  const int gravel = static_cast<int>(std::lround(area * o.gravel_per_m2));
  for (int i = 0; i < gravel; ++i) {
    const double d = PowerLawDiameter(0.05, 0.2, 2.0, rng);
    AddRock(t, rng.Uniform(-0.5, 0.5) * o.size_m, rng.Uniform(-0.5, 0.5) * o.size_m, d,
            d * rng.Uniform(0.3, 0.5), rng.Uniform(0.75, 1.35), rng);
  }
  return t;
}

cv::Mat1f Render(const Terrain& t, const SunAngles& sun, double ambient) {
  const int rows = t.height.rows, cols = t.height.cols;
  const double res = t.georef.resolution_m;
  const Eigen::Vector3d s = sun.DirectionToSun();
  const double el = DegToRad(sun.elevation_deg);
  const bool shadows = sun.elevation_deg < 89.5;
  const double rise_per_step = res * std::tan(std::min(el, DegToRad(89.5)));
  const int max_steps = static_cast<int>(3.0 / res);  // shadows longer than 3 m come from relief only
  const double step_c = std::sin(DegToRad(sun.azimuth_deg)), step_r = -std::cos(DegToRad(sun.azimuth_deg));
  cv::Mat1f local_max;
  if (shadows) {
    const int k = 2 * max_steps + 1;
    cv::dilate(t.height, local_max, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  }
  cv::Mat1f out(rows, cols);
  for (int r = 0; r < rows; ++r) {
    const float* hm = t.height.ptr<float>(std::max(r - 1, 0));
    const float* hp = t.height.ptr<float>(std::min(r + 1, rows - 1));
    const float* h = t.height.ptr<float>(r);
    for (int c = 0; c < cols; ++c) {
      const double hx = (h[std::min(c + 1, cols - 1)] - h[std::max(c - 1, 0)]) / (2 * res);
      const double hy = (hm[c] - hp[c]) / (2 * res);  // north is row - 1
      const double norm = std::sqrt(hx * hx + hy * hy + 1.0);
      double lambert = std::max(0.0, (-hx * s.x() - hy * s.y() + s.z()) / norm);
      if (shadows && lambert > 0) {
        const double h0 = h[c], top = local_max(r, c);
        for (int i = 1; i <= max_steps; ++i) {
          const double ray = h0 + i * rise_per_step;
          if (ray > top) break;
          const int rr = static_cast<int>(std::lround(r + i * step_r));
          const int cc = static_cast<int>(std::lround(c + i * step_c));
          if (rr < 0 || rr >= rows || cc < 0 || cc >= cols) break;
          if (t.height(rr, cc) > ray) {
            lambert = 0;
            break;
          }
        }
      }
      out(r, c) = static_cast<float>(t.albedo(r, c) * (ambient + (1.0 - ambient) * lambert));
    }
  }
  return out;
}

OrbitalImage MakeOrbital(const Terrain& t, const cv::Mat1f& radiance, const OrbitalOptions& o) {
  const double factor = o.resolution_m / t.georef.resolution_m;
  const int f = static_cast<int>(std::lround(factor));
  if (f < 1 || std::abs(factor - f) > 1e-6)
    throw Error("synth::MakeOrbital: orbital resolution must be a multiple of the terrain's");
  cv::Mat1f blurred;
  const double sigma = o.gsd_blur_px * f;
  if (sigma > 0)
    cv::GaussianBlur(radiance, blurred, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  else
    blurred = radiance;
  OrbitalImage out;
  out.georef = {t.georef.x0, t.georef.y0, o.resolution_m, t.georef.width / f, t.georef.height / f};
  cv::resize(blurred(cv::Rect(0, 0, out.georef.width * f, out.georef.height * f)), out.image,
             cv::Size(out.georef.width, out.georef.height), 0, 0, cv::INTER_AREA);
  out.image *= o.gain_dn;
  Rng rng(o.seed);
  for (int r = 0; r < out.image.rows; ++r)
    for (int c = 0; c < out.image.cols; ++c)
      out.image(r, c) = std::clamp(static_cast<float>(out.image(r, c) + rng.Normal(0, o.noise_sigma_dn)),
                                   0.f, 65535.f);
  out.noise_sigma_dn = o.noise_sigma_dn;
  return out;
}

LocalOrthoMaker::LocalOrthoMaker(const Terrain& terrain, const cv::Mat1f& radiance,
                                 const RoverCameraOptions& options)
    : terrain_(terrain), options_(options) {
  // The ortho cell averages the image over its area (box); farther cells
  // are also blurred by the camera's coarser ground footprint.
  const double res = terrain.georef.resolution_m;
  const int box = std::max(1, static_cast<int>(std::lround(options.ortho_resolution_m / res)));
  cv::Mat1f boxed;
  cv::blur(radiance, boxed, cv::Size(box, box), cv::Point(-1, -1), cv::BORDER_REFLECT);
  for (double sigma_m : {0.0, 0.04, 0.08, 0.12}) {
    cv::Mat1f level;
    if (sigma_m > 0)
      cv::GaussianBlur(boxed, level, cv::Size(0, 0), sigma_m / res, sigma_m / res, cv::BORDER_REFLECT);
    else
      level = boxed;
    blurred_.push_back(level);
    blur_sigma_m_.push_back(sigma_m);
  }
}

LocalOrtho LocalOrthoMaker::Make(const Pose2& world_from_level, uint64_t seed) const {
  const RoverCameraOptions& o = options_;
  const double res = o.ortho_resolution_m;
  const double half_width = o.max_range_m * std::sin(DegToRad(o.half_fov_deg)) + res;
  LocalOrtho out;
  Georef g;
  g.x0 = 0.0;
  g.y0 = std::ceil(half_width / res) * res;
  g.resolution_m = res;
  g.width = static_cast<int>(std::ceil((o.camera_x_m + o.max_range_m) / res)) + 1;
  g.height = static_cast<int>(std::lround(2 * g.y0 / res));
  out.image = Raster(g, kNaN);
  out.valid = cv::Mat1b(g.height, g.width, uchar(0));

  Rng rng(seed);
  const double dem_corr_px = 1.5 / res, drop_corr_px = 0.7 / res;
  const cv::Mat1f dem_noise = SmoothNoise(g.height, g.width, dem_corr_px, rng);
  const cv::Mat1f drop_noise = SmoothNoise(g.height, g.width, drop_corr_px, rng);
  // Gaussian quantile of the dropout fraction (one-sided), by bisection on erfc.
  double drop_threshold = 10.0;
  if (o.dropout_fraction > 0) {
    double lo = -6, hi = 6;
    for (int i = 0; i < 60; ++i) {
      const double mid = 0.5 * (lo + hi);
      (0.5 * std::erfc(mid / std::sqrt(2.0)) > o.dropout_fraction ? lo : hi) = mid;
    }
    drop_threshold = 0.5 * (lo + hi);
  }

  const Eigen::Vector2d cam_l(o.camera_x_m, 0.0);
  const Eigen::Vector2d cam_w = world_from_level * cam_l;
  auto terrain_height = [&](double x, double y) {
    const Eigen::Vector2d p = terrain_.georef.WorldToPixel(x, y);
    const int c = std::clamp(static_cast<int>(std::lround(p.x())), 0, terrain_.height.cols - 1);
    const int r = std::clamp(static_cast<int>(std::lround(p.y())), 0, terrain_.height.rows - 1);
    return static_cast<double>(terrain_.height(r, c));
  };
  const double cam_z = terrain_height(world_from_level.x, world_from_level.y) + o.camera_height_m;
  const double tan_half = std::tan(DegToRad(o.half_fov_deg));

  for (int r = 0; r < g.height; ++r) {
    for (int c = 0; c < g.width; ++c) {
      const Eigen::Vector2d p_l = g.PixelToWorld(c, r);
      const Eigen::Vector2d ray = p_l - cam_l;
      const double range = ray.norm();
      if (range < o.min_range_m || range > o.max_range_m || ray.x() <= 0 ||
          std::abs(ray.y()) > tan_half * ray.x())
        continue;
      if (drop_noise(r, c) > drop_threshold) continue;  // stereo failure
      const Eigen::Vector2d dir = ray / range;
      // Stereo range error grows as r^2 and is spatially correlated.
      const double dem_err = o.dem_error_at_10m_m * (range / 10.0) * (range / 10.0) * dem_noise(r, c);
      const Eigen::Vector2d seen_w = world_from_level * (p_l + dem_err * dir);
      // Occlusion: the ray from the ground point to the camera must clear the terrain.
      const Eigen::Vector2d ground_w = world_from_level * p_l;
      const double z0 = terrain_height(ground_w.x(), ground_w.y());
      bool occluded = false;
      const double step = terrain_.georef.resolution_m;
      for (double d = 2 * step; d < range; d += step) {
        const double frac = d / range;
        const double ray_z = z0 + frac * (cam_z - z0);
        if (ray_z - z0 > 0.9) break;  // above any rock
        const Eigen::Vector2d q = ground_w + frac * (cam_w - ground_w);
        if (terrain_height(q.x(), q.y()) > ray_z + 0.01) {
          occluded = true;
          break;
        }
      }
      if (occluded) continue;
      // Ground footprint of one image pixel along the range: blur.
      const double grazing = std::atan2(o.camera_height_m, range);
      const double footprint = range * o.ifov_rad / std::sin(grazing);
      const double sigma = 0.5 * footprint;
      size_t level = 0;
      for (size_t i = 1; i < blur_sigma_m_.size(); ++i)
        if (sigma > 0.5 * (blur_sigma_m_[i - 1] + blur_sigma_m_[i])) level = i;
      const Eigen::Vector2d px = terrain_.georef.WorldToPixel(seen_w.x(), seen_w.y());
      const float radiance = SampleBilinear(blurred_[level], px.x(), px.y());
      if (!std::isfinite(radiance)) continue;
      const double v = std::clamp(o.gain * radiance + o.offset, 0.0, 1.0);
      const double dn = 255.0 * std::pow(v, 1.0 / o.gamma) + rng.Normal(0, o.noise_dn);
      out.image.data(r, c) = static_cast<float>(std::clamp(dn, 0.0, 255.0));
      out.valid(r, c) = 255;
    }
  }
  return out;
}

StudyScene MakeStudyScene(const TerrainOptions& terrain, const OrbitalOptions& orbital,
                          const SunAngles& orbital_sun, double step_m) {
  StudyScene s;
  s.terrain = MakeTerrain(terrain);
  s.orbital = MakeOrbital(s.terrain, Render(s.terrain, orbital_sun), orbital);
  s.trajectory = FigureEightTrajectory(14.0, 18.0, step_m);
  return s;
}

std::vector<LocalOrtho> MakeLocalOrthos(const StudyScene& scene, const SunAngles& rover_sun,
                                        const RoverCameraOptions& camera, uint64_t seed) {
  const cv::Mat1f radiance = Render(scene.terrain, rover_sun);
  const LocalOrthoMaker maker(scene.terrain, radiance, camera);
  std::vector<LocalOrtho> out;
  out.reserve(scene.trajectory.size());
  for (size_t i = 0; i < scene.trajectory.size(); ++i)
    out.push_back(maker.Make(scene.trajectory[i], seed + i));
  return out;
}

std::vector<Pose2> FigureEightTrajectory(double a, double b, double step_m) {
  if (!(step_m > 0)) throw Error("synth::FigureEightTrajectory: step_m must be positive");
  // x = a sin t, y = b sin t cos t; dense polyline, then resampled by arc length.
  const int dense = 20000;
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i <= dense; ++i) {
    const double t = 2 * M_PI * i / dense;
    pts.emplace_back(a * std::sin(t), b * std::sin(t) * std::cos(t));
  }
  std::vector<Pose2> out;
  double next = 0, acc = 0;
  for (int i = 1; i <= dense; ++i) {
    const Eigen::Vector2d d = pts[i] - pts[i - 1];
    const double len = d.norm();
    while (acc + len >= next) {
      const double f = (next - acc) / len;
      const Eigen::Vector2d p = pts[i - 1] + f * d;
      out.emplace_back(p.x(), p.y(), std::atan2(d.y(), d.x()));
      next += step_m;
    }
    acc += len;
  }
  return out;
}

}  // namespace alper::dicor::synth
