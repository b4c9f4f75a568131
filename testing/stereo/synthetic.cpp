#include "alper/testing/stereo/synthetic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/core/utility.hpp>

#include "alper/core/rng.h"

namespace alper::stereo {
namespace {

// Uniform [0, 1) from integer lattice coordinates.
inline double Hash(int64_t ix, int64_t iy, uint64_t seed, uint64_t salt) {
  uint64_t s = seed * 0x9E3779B97F4A7C15ull ^ (static_cast<uint64_t>(ix) * 0xD1B54A32D192ED03ull) ^
               (static_cast<uint64_t>(iy) * 0xABC98388FB8FAC03ull) ^ (salt * 0x8CB92BA72F3D8DD7ull);
  return (SplitMix64(s) >> 11) * (1.0 / 9007199254740992.0);
}

inline double Smooth(double t) { return t * t * (3 - 2 * t); }

double ValueNoise(double x, double y, double wavelength, uint64_t seed, uint64_t salt) {
  const double gx = x / wavelength, gy = y / wavelength;
  const double fx = std::floor(gx), fy = std::floor(gy);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  const double tx = Smooth(gx - fx), ty = Smooth(gy - fy);
  const double a = Hash(ix, iy, seed, salt), b = Hash(ix + 1, iy, seed, salt);
  const double c = Hash(ix, iy + 1, seed, salt), d = Hash(ix + 1, iy + 1, seed, salt);
  return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
}

constexpr double kRockCell = 2.0;  // m, lattice of rock sites


}  // namespace

namespace {

struct Rock {
  bool present = false;
  double cx = 0, cy = 0, radius = 0, height = 0;
};

// The rock of the 2 m lattice cell holding (x, y), and the cell's bounds.
Rock RockOfCell(const SyntheticTerrain& t, double x, double y, double* fx, double* fy) {
  *fx = std::floor(x / kRockCell);
  *fy = std::floor(y / kRockCell);
  const auto ix = static_cast<int64_t>(*fx), iy = static_cast<int64_t>(*fy);
  Rock r;
  if (Hash(ix, iy, t.seed, 21) >= t.rock_fraction) return r;
  // Centre within the middle half of the cell, radius <= 0.5 m: the rock stays inside its cell.
  r.present = true;
  r.cx = (*fx + 0.25 + 0.5 * Hash(ix, iy, t.seed, 22)) * kRockCell;
  r.cy = (*fy + 0.25 + 0.5 * Hash(ix, iy, t.seed, 23)) * kRockCell;
  const double dia =
      t.rock_min_diameter_m + (t.rock_max_diameter_m - t.rock_min_diameter_m) * Hash(ix, iy, t.seed, 24);
  r.radius = 0.5 * std::min(dia, 1.0);
  r.height = t.rock_height_ratio * dia;
  return r;
}

double RockHeight(const Rock& r, double x, double y) {
  if (!r.present) return 0;
  const double q = ((x - r.cx) * (x - r.cx) + (y - r.cy) * (y - r.cy)) / (r.radius * r.radius);
  return q < 1 ? r.height * (1 - q) * (1 - q) : 0;
}

double Undulation(const SyntheticTerrain& t, double x, double y) {
  const double p1 = 6.2832 * Hash(1, 2, t.seed, 11), p2 = 6.2832 * Hash(3, 4, t.seed, 11);
  return t.undulation_m * (std::sin(0.35 * x + p1) * std::cos(0.27 * y + p2) +
                           0.5 * std::sin(0.8 * x - 0.6 * y + p1 + p2));
}

}  // namespace

double SyntheticTerrain::Height(double x, double y) const {
  double fx, fy;
  return Undulation(*this, x, y) + RockHeight(RockOfCell(*this, x, y, &fx, &fy), x, y);
}

double SyntheticTerrain::Albedo(double x, double y) const {
  static const double kWave[] = {2.0, 1.0, 0.5, 0.25, 0.12, 0.06, 0.04};
  static const double kAmp[] = {40, 30, 26, 24, 22, 20, 14};
  double a = 128;
  for (int o = 0; o < 7; ++o) a += 2 * kAmp[o] * (ValueNoise(x, y, kWave[o], seed, 100 + o) - 0.5);
  return std::clamp(a, 30.0, 225.0);
}

SyntheticPair RenderSyntheticPair(const SyntheticTerrain& terrain, const CameraModel& cam,
                                  const Pose3& world_from_camera, double max_range_m) {
  SyntheticPair out;
  out.left = cv::Mat1b(cam.height, cam.width);
  out.right = cv::Mat1b(cam.height, cam.width);
  out.depth = cv::Mat1f(cam.height, cam.width);
  const double top = 1.5 * terrain.undulation_m +
                     terrain.rock_height_ratio * terrain.rock_max_diameter_m + 0.01;
  const Eigen::Matrix3d r = world_from_camera.rotation.toRotationMatrix();
  // Bounds on |∇h|: undulation <= 0.94 A; a rock flank <= 1.54 H / R = 3.08 height ratio.
  const double undulation_slope = 0.95 * terrain.undulation_m + 0.01;
  const double lipschitz = undulation_slope + 3.1 * terrain.rock_height_ratio + 0.05;
  for (int eye = 0; eye < 2; ++eye) {
    const Eigen::Vector3d o =
        world_from_camera * Eigen::Vector3d(eye == 0 ? 0.0 : cam.baseline_m, 0, 0);
    cv::Mat1b& img = eye == 0 ? out.left : out.right;
    cv::parallel_for_(cv::Range(0, cam.height), [&](const cv::Range& rows) {
      for (int v = rows.start; v < rows.end; ++v)
        for (int u = 0; u < cam.width; ++u) {
          const Eigen::Vector3d ray_c((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
          const double norm = ray_c.norm();
          const Eigen::Vector3d d = r * (ray_c / norm);
          const double dxy = std::hypot(d.x(), d.y());
          const double rate = lipschitz * dxy + std::abs(d.z());
          const double s_max = max_range_m * norm;  // planar depth max_range_m
          double s = 0;
          if (o.z() > top) s = d.z() < 0 ? (o.z() - top) / -d.z() : s_max + 1;
          bool hit = false;
          for (int it = 0; it < 4000 && s <= s_max; ++it) {
            const Eigen::Vector3d p = o + s * d;
            double fx, fy;
            const Rock rock = RockOfCell(terrain, p.x(), p.y(), &fx, &fy);
            const double g =
                p.z() - Undulation(terrain, p.x(), p.y()) - RockHeight(rock, p.x(), p.y());
            if (g < 2e-4) {
              hit = true;
              break;
            }
            if (p.z() > top && d.z() >= 0) break;
            // Horizontal distance within which the surface is the undulation alone: to
            // the cell border (rocks stay inside their cell) and to this cell's rock.
            double free_xy = std::min({p.x() - fx * kRockCell, (fx + 1) * kRockCell - p.x(),
                                       p.y() - fy * kRockCell, (fy + 1) * kRockCell - p.y()});
            if (rock.present)
              free_xy = std::min(free_xy, std::hypot(p.x() - rock.cx, p.y() - rock.cy) - rock.radius);
            double step;
            if (free_xy > 1e-3) {
              step = g / (undulation_slope * dxy + std::abs(d.z()));
              if (dxy > 0) step = std::min(step, free_xy / dxy + 1e-4);
            } else {
              step = g / rate;
            }
            s += std::max(step, 1e-5);
          }
          float depth = std::numeric_limits<float>::quiet_NaN();
          uchar value = 200;
          if (hit) {
            const Eigen::Vector3d p = o + s * d;
            depth = static_cast<float>(s / norm);
            value = static_cast<uchar>(std::lround(terrain.Albedo(p.x(), p.y())));
          }
          img(v, u) = value;
          if (eye == 0) out.depth(v, u) = depth;
        }
    });
  }
  return out;
}

CameraModel SyntheticCamera(int width, int height) {
  CameraModel c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = (width / 2.0) / std::tan(DegToRad(30.0));
  c.cx = (width - 1) / 2.0;
  c.cy = (height - 1) / 2.0;
  c.baseline_m = 0.2;
  c.rectified = true;
  return c;
}

Pose3 SyntheticRoverFromCamera(double pan_deg, double tilt_deg, double mast_height_m) {
  const Eigen::Matrix3d r_ptu =
      (Eigen::AngleAxisd(DegToRad(pan_deg), Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(-DegToRad(tilt_deg), Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  Eigen::Matrix3d r0;
  r0 << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Vector3d head(0.3, 0, mast_height_m);
  const Eigen::Vector3d t = head + r_ptu * Eigen::Vector3d(0, 0.1, 0);
  return Pose3(Eigen::Quaterniond(r_ptu * r0), t);
}

}  // namespace alper::stereo
