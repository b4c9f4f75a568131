#pragma once

// Synthetic but realistic DICOR inputs built in C++, for the unit tests and the
// benchmark when no generated dataset is at hand: a Mars-like terrain (relief,
// roughness, rocks, gravel, albedo patches), rendered under a given sun with
// Lambert shading and cast shadows; an orbital orthoimage (HiRISE-like:
// blurred, down-sampled to 0.25 m, noised, 16-bit DN); and local orthoimages
// in the level rover frame L as a forward-looking stereo bench sees them
// (fan-shaped footprint 1-12 m ahead, occlusions behind rocks, range-dependent
// blur and stereo-DEM displacement, camera gain/gamma/noise/8-bit
// quantisation, stereo dropouts). Nothing here is used by the localiser itself.

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/core/raster.h"
#include "alper/localizers/dicor/local_ortho.h"

namespace alper::dicor::synth {

struct TerrainOptions {
  double size_m = 96.0;            // m, side of the square site centred on the origin
  double resolution_m = 0.05;      // m, fine grid of heights and albedo
  double rock_spacing_m = 4.0;     // m, mean rock-to-rock distance of 0.2-1 m rocks (Table 1: 2, 4, 6)
  double gravel_per_m2 = 1.0;      // stones of 5-20 cm per m^2
  double albedo_contrast = 0.10;   // relative std of the soil albedo (scales 0.25-16 m)
  double relief_m = 0.35;          // m, std of the large-scale relief (scales 6-30 m)
  double roughness_m = 0.025;      // m, std of the small-scale relief (0.3-1.5 m): sun-dependent texture
  bool river_bed = false;          // a meandering dry channel across the site (paper 4.3.3)
  double river_contrast = 0.35;    // relative albedo drop in the channel bed
  uint64_t seed = 1;
};

struct Terrain {
  Georef georef;       // world frame, fine resolution
  cv::Mat1f height;    // m
  cv::Mat1f albedo;    // [0, 1]
  cv::Mat1b rock;      // 255 on rocks and gravel (for diagnostics)
};

Terrain MakeTerrain(const TerrainOptions& options);

// Radiance of the terrain under a sun (Lambert + sky ambient + cast shadows),
// same grid as the terrain.
cv::Mat1f Render(const Terrain& terrain, const SunAngles& sun, double ambient = 0.15);

struct OrbitalOptions {
  double resolution_m = 0.25;  // m, HiRISE-like
  double gsd_blur_px = 0.6;    // output px, sigma of the blur before down-sampling
  double noise_sigma_dn = 150; // DN (16-bit scale), additive Gaussian (SNR ~ 70)
  double gain_dn = 40000;      // DN per unit radiance
  uint64_t seed = 7;
};

struct OrbitalImage {
  Georef georef;
  cv::Mat1f image;  // DN
  double noise_sigma_dn = 0;
};

OrbitalImage MakeOrbital(const Terrain& terrain, const cv::Mat1f& radiance,
                         const OrbitalOptions& options);

struct RoverCameraOptions {
  double ortho_resolution_m = 0.25;   // m, the local orthoimage grid in L
  double min_range_m = 1.0;           // m, near edge of the footprint
  double max_range_m = 12.0;          // m, far edge
  double half_fov_deg = 32.0;         // deg, half horizontal field of view
  double camera_x_m = 0.3;            // m, camera position in L (forward)
  double camera_height_m = 1.4;       // m, above the ground under the rover
  double ifov_rad = 1.6e-3;           // rad per image pixel (640 px over ~60 deg)
  double dem_error_at_10m_m = 0.12;   // m, std of the stereo range error at 10 m (grows as r^2)
  double dropout_fraction = 0.05;     // fraction of the footprint lost to stereo failures (blobs)
  double gain = 0.9;                  // camera response: DN = 255 (gain L + offset)^(1/gamma)
  double offset = 0.02;
  double gamma = 2.2;
  double noise_dn = 1.5;              // DN, read noise before quantisation
};

// Makes local orthoimages of one rendering (one rover sun).
class LocalOrthoMaker {
 public:
  LocalOrthoMaker(const Terrain& terrain, const cv::Mat1f& radiance,
                  const RoverCameraOptions& options);
  // What the stereo bench at true pose `world_from_level` sees, in L at the
  // orthoimage resolution. `seed` draws the acquisition's noise (same seed,
  // same image).
  LocalOrtho Make(const Pose2& world_from_level, uint64_t seed) const;
  const RoverCameraOptions& options() const { return options_; }

 private:
  const Terrain& terrain_;
  RoverCameraOptions options_;
  std::vector<cv::Mat1f> blurred_;     // radiance box-filtered to the ortho cell, then
  std::vector<double> blur_sigma_m_;   // extra Gaussian blur per level
};

// A study scene: terrain, its orbital orthoimage under the orbital sun and a
// figure-eight trajectory, ready for local orthoimages under any rover sun.
struct StudyScene {
  Terrain terrain;
  OrbitalImage orbital;
  std::vector<Pose2> trajectory;  // world_from_level per frame
};
StudyScene MakeStudyScene(const TerrainOptions& terrain, const OrbitalOptions& orbital,
                          const SunAngles& orbital_sun, double step_m = 0.3);
// The local orthoimage of every trajectory frame under `rover_sun` (frame i
// drawn with seed + i).
std::vector<LocalOrtho> MakeLocalOrthos(const StudyScene& scene, const SunAngles& rover_sun,
                                        const RoverCameraOptions& camera, uint64_t seed);

// A figure-eight loop centred on the origin, one pose per `step_m` of arc
// (the paper's datasets: about 0.3 m), heading along the path.
std::vector<Pose2> FigureEightTrajectory(double half_width_m, double half_height_m, double step_m);

}  // namespace alper::dicor::synth
