#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/core/raster.h"
#include "alper/core/rng.h"

namespace alper::cm::synthetic {

// Synthetic but realistic CM inputs built in C++, for unit tests, the
// benchmark and the Monte-Carlo harness, before (and beside) the Blender
// datasets: a gently undulating terrain with rocks drawn from the generator's
// size-frequency law (generator/alper_gen/rocks.py: Golombek, main population
// 20 cm - 1 m set by its mean nearest-neighbour distance, gravel, boulders), a
// random-turns trajectory, local DEMs in the level rover frame L as stereo
// would give them (5 cm cells, noise growing with range, NaN behind rocks and
// outside the field of view, dropouts), and an orbital orthoimage.

struct TerrainOptions {
  double relief_amplitude_m = 0.15;   // r.m.s. height of the gentle undulation (m)
  double relief_wavelength_m = 16.0;  // its longest wavelength (m)
  double micro_amplitude_m = 0.015;   // r.m.s. of the cm-scale micro-relief (m; generator default)
  double micro_wavelength_m = 1.2;    // its longest wavelength (m)
};

// A smooth random height field: sums of plane waves with seeded directions
// and phases (deterministic).
class Terrain {
 public:
  Terrain() = default;
  Terrain(const TerrainOptions& options, uint64_t seed);
  double Height(double x, double y) const;  // m, world frame

 private:
  struct Wave {
    double kx, ky, phase, amplitude;
  };
  std::vector<Wave> waves_;
};

struct RockFieldOptions {
  // Main population (catalogued): the generator's law and parameters.
  double mean_rock_distance_m = 4.0;  // mean nearest-neighbour distance: lambda = 1 / (4 d^2) per m^2
  // Alternative reading of the paper's "mean rock-to-rock distance" d: one
  // rock per d^2 (lambda = 1 / d^2, 4 times denser), sizes uniform in
  // [diameter_min_m, diameter_max_m] instead of the Golombek law ("paper-like").
  bool paper_like = false;
  double diameter_min_m = 0.2;
  double diameter_max_m = 1.0;
  double height_ratio_min = 0.3;      // height above ground / diameter
  double height_ratio_max = 0.6;
  double elongation_max = 1.6;        // ratio of the horizontal axes
  double path_clearance_m = 0.7;      // rocks are kept this far from the path
  // Gravel (< 20 cm, not catalogued; clutter for the rover) near the path.
  double gravel_per_m2 = 6.0;
  double gravel_diameter_min_m = 0.03;
  double gravel_diameter_max_m = 0.2;
  double gravel_render_min_m = 0.06;  // smaller pieces are not modelled (below DEM resolution)
  double gravel_corridor_m = 14.0;    // gravel within this distance of the path
  // Boulders (catalogued, larger than the CM landmark class).
  double boulders_per_ha = 3.0;
  double boulder_diameter_min_m = 1.0;
  double boulder_diameter_max_m = 2.5;
  double boulder_clearance_m = 3.0;
};

struct TrajectoryOptions {
  double length_m = 60.0;       // path length (m)
  double step_m = 0.3;          // distance between acquisitions (m; paper: 0.30)
  double turn_every_m = 6.0;    // distance between heading changes (m)
  double max_turn_deg = 35.0;   // largest heading change at a turn (deg)
  double margin_m = 12.0;       // the path stays this far inside the site edge (m)
};

struct SceneOptions {
  double size_m = 100.0;        // square site centred on the origin (m)
  TerrainOptions terrain;
  RockFieldOptions rocks;
  TrajectoryOptions trajectory;
  uint64_t seed = 1;
};

// A rock-like bump on the terrain: an elliptical dome.
struct Bump {
  double x = 0, y = 0;          // centre, world (m)
  double diameter_m = 0;        // largest horizontal extent (m)
  double height_m = 0;          // top above the terrain (m)
  double yaw = 0;               // orientation of the long axis (rad)
  double elongation = 1;        // long / short axis
  int kind = 1;                 // 0 gravel, 1 main population, 2 boulder
  double base_z = 0;            // terrain height at the centre (m)
  // Height above the terrain at a world point (0 outside the footprint).
  double Profile(double px, double py) const;
  double Radius() const { return 0.5 * diameter_m; }
};

struct Scene {
  SceneOptions options;
  Terrain terrain;
  std::vector<Bump> bumps;              // every modelled bump (gravel included)
  std::vector<Rock> catalogue;          // rocks.csv: bumps with diameter >= 0.2 m
  std::vector<Pose3> poses;             // world_from_rover per frame (ground truth)
  std::vector<double> distance_m;       // driven up to each frame (m)
  // Bumps whose centre is within `radius_m` of a point.
  std::vector<int> BumpsNear(double x, double y, double radius_m) const;
  double SurfaceHeight(double x, double y) const;  // terrain + bumps (m)

  // Spatial hash of bumps (filled by MakeScene).
  double hash_cell_m = 2.0;
  int hash_n = 0;
  double hash_x0 = 0, hash_y0 = 0;
  std::vector<std::vector<int>> hash;
};

// Throws alper::Error if the trajectory cannot be placed inside the site.
Scene MakeScene(const SceneOptions& options);

// The stereo rig and the DEM grid (defaults: the generator's camera, the
// stereo engineer's 5 cm DEM in L).
struct DemOptions {
  double x_min_m = 0.5, x_max_m = 12.5;  // DEM extent in L (m; stereo's default 12 m x 12 m grid)
  double y_half_width_m = 6.0;           // DEM covers y in [-w, w] (m)
  double resolution_m = 0.05;            // cell size (m)
  double mast_x_m = 0.3;                 // forward offset of the camera (m)
  double mast_height_m = 1.5;            // camera height above the rover origin (m)
  double tilt_deg = -25.0;               // camera tilt (positive up)
  double hfov_deg = 60.0;
  int width_px = 640, height_px = 512;
  double baseline_m = 0.2;
  double disparity_sigma_px = 0.25;      // stereo matching noise (px)
  double noise_floor_m = 0.003;          // height noise at zero range (m)
  double max_range_m = 9.4;              // no stereo beyond (m, 3D; stereo's sigma_Z <= 0.2 m bound)
  double dropout_block_m = 0.3;          // stereo dropouts come in blocks this large (m)
  double dropout_probability = 0.01;     // of a block, at zero range
  double dropout_per_m = 0.003;          // added per metre of range
};

// The local DEM of one acquisition, in the level rover frame L, heights
// relative to the rover origin. `rng` draws the stereo noise.
Raster RenderDem(const Scene& scene, const Pose3& world_from_rover, const DemOptions& options,
                 Rng& rng);

struct OrthoOptions {
  double resolution_m = 0.25;      // output pixel (m)
  int oversample = 4;              // rendered at resolution / oversample
  double blur_sigma_px = 0.5;      // Gaussian blur, output px
  double noise_sigma_dn = 60.0;    // additive noise, DN
  double gain_dn = 60000.0;        // DN of a white surface lit at normal incidence
  double sun_elevation_deg = 45.0;
  double sun_azimuth_deg = 135.0;  // clockwise from north
  double ambient_fraction = 0.25;  // sky irradiance / sun irradiance
  double soil_albedo = 0.43;
  double soil_albedo_variation = 0.35;  // relative amplitude of the multi-scale albedo
  double rock_albedo = 0.31;
  double rock_albedo_variation = 0.3;
};

// Renders the orthoimage of the region `georef` (north-up, resolution_m must
// equal options.resolution_m): Lambertian shading, cast shadows, blur,
// box-averaging, noise. Deterministic given the rng.
cv::Mat1w RenderOrtho(const Scene& scene, const Georef& georef, const OrthoOptions& options, Rng& rng);

}  // namespace alper::cm::synthetic
