#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/raster.h"

namespace alper::cm {

// Rock extraction from one local DEM (paper section 3.2, Figure 4):
//   grid creation  - the DEM is divided into square cells of cell_size_m;
//   plane fitting  - a RANSAC plane per cell (the local ground), or with
//                    ground_model kQuadratic a robust quadratic grown from it;
//   blob detection - height above the ground planes (blended bilinearly
//                    between cell centres), thresholded against the DEM
//                    noise, morphological opening, connected components
//                    characterised by size, height and shape; the components
//                    that meet the geometric requirements are candidates.
// The DEM is a core Raster in the level rover frame L (x forward, y left, z
// up; the georef's "x0/y0" are L coordinates of the north-west = rear-left
// corner), NaN no-data, as stereo produces it.

// DEM height noise model used by the thresholds: 1-sigma height error at
// horizontal range r from the sensor, sigma0_m + per_m2 * r^2.
struct DemNoiseModel {
  double sigma0_m = 0.004;    // m, at zero range
  double per_m2 = 0.0004;     // m per m^2 of range (stereo depth error grows with r^2)
  double Sigma(double range_m) const { return sigma0_m + per_m2 * range_m * range_m; }
  void Check() const;
};

struct PlaneFitOptions {
  int ransac_iterations = 12;        // 3-point hypotheses per cell
  int score_points = 80;             // at most this many points score a hypothesis
  double inlier_threshold_m = 0.025; // |z - plane| of an inlier, at least (m)
  double inlier_threshold_sigmas = 2.5;  // and at least this many DEM sigmas
  double max_slope = 1.0;            // steepest accepted plane (dz per m; 1 = 45 deg)
  // A point below a hypothesis by more than the inlier threshold counts as
  // -below_penalty inliers: the ground is the lowest dominant plane, rocks
  // stand on it.
  double below_penalty = 2.0;
  int refinement_iterations = 2;     // least-squares refits on the inliers
  void Check() const;
};

// The local ground of a cell.
enum class GroundModel {
  kPlanes,     // the RANSAC plane (the paper's)
  // A quadratic surface fitted to the cell's points and those of its
  // neighbours within ground_margin_m, grown from the RANSAC plane by
  // least-squares refits on the points near the current surface: it follows
  // relief curved on the scale of a cell (hills of a few metres), which a
  // plane cuts (docs/cm.md, "A quadratic ground").
  kQuadratic,
};

struct RockExtractionOptions {
  double cell_size_m = 1.5;          // plane-fitting cell (paper: 1-2 m)
  GroundModel ground_model = GroundModel::kPlanes;
  double ground_margin_m = 0.75;     // kQuadratic: the fit reaches this far beyond the cell (m, <= cell_size_m)
  int quadratic_iterations = 3;      // kQuadratic: least-squares refits
  double min_cell_valid_fraction = 0.12;  // of a cell's pixels, to fit its plane
  int min_cell_points = 30;          // and at least this many valid pixels
  PlaneFitOptions plane;
  DemNoiseModel noise;
  double height_threshold_m = 0.035;     // a rock pixel is at least this high above the plane (m)
  // and at least this many local height sigmas: the larger of the noise
  // model and the robust spread of the plane residuals of the cells around
  double height_threshold_sigmas = 3.0;
  // Local ground refinement: the mean residual of the ground pixels over this
  // window (m) is subtracted from the heights (relief shorter than a cell);
  // 0 disables it (the paper's planes only).
  double ground_window_m = 0.7;
  // Side of the square structuring element of the morphological opening that
  // removes isolated pixels and thin lines (0 or 1: none). 2 keeps the
  // smallest rocks (a 20 cm rock may show only 5-6 cells at 5 m).
  int opening_size_px = 2;
  // Geometric requirements of a rock candidate (paper: the 30 cm - 1 m class).
  double min_diameter_m = 0.15;      // lateral extent, seen across the line of sight (m; docs/cm.md)
  double max_diameter_m = 1.6;
  double min_height_m = 0.05;        // top above the ground plane (m)
  double max_height_m = 1.5;
  double min_height_ratio = 0.12;    // height / diameter: rejects low mounds
  double min_peak_sigmas = 4.5;      // the top is at least this many local noise sigmas high
  double max_elongation = 3.5;       // ratio of the blob's principal axes (half-hidden rocks ~2)
  double min_range_m = 1.0;          // horizontal distance from the sensor (m)
  double max_range_m = 9.0;
  Eigen::Vector2d sensor_in_level = Eigen::Vector2d::Zero();  // where ranges are measured from (m, L)
  // Position uncertainty of a candidate, 1-sigma per axis: sigma0 + per_m2 r^2.
  double position_sigma0_m = 0.05;
  double position_sigma_per_m2 = 0.0015;

  void Check() const;  // throws alper::Error naming the bad member
};

struct RockCandidate {
  Eigen::Vector2d point_in_level = Eigen::Vector2d::Zero();  // m, height-weighted centroid
  double diameter_m = 0;    // lateral extent across the line of sight (m)
  double height_m = 0;      // highest point above the ground plane (m)
  double area_m2 = 0;       // visible area above the threshold (m^2)
  double elongation = 1;    // principal axes ratio (>= 1)
  double range_m = 0;       // horizontal distance from the sensor (m)
  double sigma_m = 0;       // position uncertainty, 1-sigma per axis (m)
  double noise_sigma_m = 0; // local DEM height noise around it (m)
  // Shape, for studies: the mean height of the blob's rim (its pixels next
  // to the ground) and of the whole blob, over its highest point.
  double rim_ratio = 0, fill_ratio = 0;
};

struct RockExtractionReport {
  // Mean wall-clock time of the stages (ms), Table 2 of the paper.
  double grid_ms = 0, plane_ms = 0, blob_ms = 0, total_ms = 0;
  int valid_pixels = 0;
  int cells = 0, fitted_cells = 0;
  int blobs = 0;            // connected components after the opening
  int candidates = 0;
  int rejected_size = 0, rejected_height = 0, rejected_shape = 0, rejected_range = 0;
  std::string message;      // empty, or why there is no candidate ("no valid DEM pixel")
};

// Optional intermediate products, for tests and figures.
struct RockExtractionDebug {
  cv::Mat1f height_above_ground;  // m, NaN where undefined
  cv::Mat1b mask;                 // 255 = rock pixel, after the opening
  std::vector<RockCandidate> blobs;   // every characterised blob, kept or not
  std::vector<std::string> verdicts;  // per blob: "kept" or why it was rejected
};

// Never throws on DEM content (NaN-filled, flat, empty): it reports. Throws
// alper::Error on invalid options or a DEM whose georef is unusable.
std::vector<RockCandidate> ExtractRocks(const Raster& dem_in_level,
                                        const RockExtractionOptions& options,
                                        RockExtractionReport* report = nullptr,
                                        RockExtractionDebug* debug = nullptr);

}  // namespace alper::cm
