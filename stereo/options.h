#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace alper::stereo {

// Options of the stereo pipeline (docs/stereo.md). Every member has a default
// and a unit; Check() throws alper::Error naming the member and its value.

// OpenCV StereoSGBM and its post-processing.
struct DisparityOptions {
  std::string mode = "sgbm";     // "sgbm" (5 paths, one pass), "3way", "hh" (8 paths), "hh4"
  int num_disparities = 0;       // px, multiple of 16; 0 = from min_depth_m (ceil to 16)
  double min_depth_m = 1.2;      // m, nearest depth to match when num_disparities = 0
  int block_size = 5;            // px, odd, matching window side
  int p1 = 8;                    // SGM penalty for |Δd| = 1, times block_size² (one channel)
  int p2 = 32;                   // SGM penalty for |Δd| > 1, times block_size²
  int pre_filter_cap = 63;       // clip of the x-derivative prefilter (1..63)
  int uniqueness_ratio = 10;     // %, margin of the best cost over the second best
  int lr_max_diff_px = 1;        // px, OpenCV's internal left-right check (disp12MaxDiff);
                                 // < 0 disables
  std::string lr_check = "warp"; // our left-right check after SGBM: "warp" (a left pixel is
                                 // invalid when a nearer left pixel maps to the same right
                                 // pixel: occluded in the right view; ~1 % of SGBM's cost),
                                 // "full" (right disparity by a second SGBM on the mirrored
                                 // pair, |dL - dR| <= lr_tolerance_px; doubles the cost), "none"
  double lr_tolerance_px = 1.0;  // px, tolerance of lr_check
  int speckle_window_px = 200;   // px, largest blob removed as a speckle; 0 disables
  int speckle_range_px = 2;      // px, disparity variation inside one blob
  bool pad_left = true;          // pad both images on the left by num_disparities columns so
                                 // that SGBM also matches the left border band
  double min_texture_std = 1.5;  // grey levels: a left pixel whose block_size² window varies
                                 // less is not matched (a uniform sky takes arbitrary
                                 // disparities, walls at the camera's height); 0 disables
  void Check() const;
  // The numDisparities used for a camera of focal fx_px and baseline_m;
  // throws alper::Error outside (0, kMaxDisparities].
  int NumDisparities(double fx_px, double baseline_m) const;
  static constexpr double kMaxDisparities = 4096;
};

// Disparity to a point cloud.
struct CloudOptions {
  double sigma_disparity_px = 0.25;  // px, σd of the depth error model σZ = Z²σd/(fB)
  double max_depth_sigma_m = 0.2;    // m, points with σZ above this are dropped
  double min_depth_m = 0.5;          // m, points nearer than this are dropped
  void Check() const;
  // Largest depth kept: sqrt(max_depth_sigma_m · f · B / σd), m.
  double MaxDepth(double fx_px, double baseline_m) const;
};

// The local DEM grid, axis-aligned in its frame (L, R or W).
struct DemOptions {
  double cell_m = 0.05;             // m, fine cell size
  double size_x_m = 12.0;           // m, extent along the frame's x; multiple of the orbital res.
  double size_y_m = 12.0;           // m, extent along the frame's y; multiple of the orbital res.
  double center_distance_m = 6.5;   // m, grid centre from the rover origin along the camera's
                                    // horizontal viewing direction
  int min_count = 1;                // points a cell needs to get a height
  int fill_max_cells = 0;           // fill enclosed no-data holes up to this area, cells; 0 = off
  void Check(double orbital_resolution_m) const;
};

// The local orthoimage.
struct OrthoOptions {
  double orbital_resolution_m = 0.25;  // m, the coarse grid (orbital orthoimage resolution);
                                       // a multiple of dem.cell_m
  double min_valid_fraction = 0.25;    // fine cells valid in a coarse cell for it to be valid
  void Check() const;
};

struct StereoOptions {
  DisparityOptions disparity;
  CloudOptions cloud;
  DemOptions dem;
  OrthoOptions ortho;

  void Check() const;
  // Fine cells per coarse (orbital) cell along one axis.
  int CoarseFactor() const;
  nlohmann::json ToJson() const;
  // Reads the keys present over the defaults; unknown keys are errors.
  static StereoOptions FromJson(const nlohmann::json& j, const std::string& source);
  // 12 hex digits of SHA-256 of ToJson() and the algorithm version: the cache
  // folder name, so that a change of any parameter never reuses products.
  std::string Key() const;
};

// Bumped whenever the products change for the same options.
constexpr const char* kStereoAlgorithmVersion = "stereo-1";

}  // namespace alper::stereo
