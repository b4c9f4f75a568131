#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/stereo/dem.h"
#include "alper/stereo/options.h"

namespace alper::stereo {

// Disparity against a ground-truth disparity (NaN or <= 0 = unknown).
struct DisparityScore {
  long gt_valid = 0;             // pixels with a ground-truth disparity
  long returned = 0;             // of those, pixels with an output disparity
  double density = 0;            // returned / gt_valid
  double bad1_all = 0;           // (|Δd| > 1 px or no output) / gt_valid
  double bad2_all = 0;           // (|Δd| > 2 px or no output) / gt_valid
  double bad1_returned = 0;      // |Δd| > 1 px / returned
  double bad2_returned = 0;      // |Δd| > 2 px / returned
  double rms_inlier_px = 0;      // RMS of Δd over returned pixels with |Δd| <= 1 px
};
DisparityScore ScoreDisparity(const cv::Mat1f& disparity, const cv::Mat1f& gt_disparity);

// f·B/Z of a planar depth map; NaN where the depth is not finite and positive.
cv::Mat1f DisparityFromDepth(const cv::Mat1f& depth, const CameraModel& camera);

// Depth error of returned pixels per range bin of the true depth.
struct RangeBin {
  double lo_m = 0, hi_m = 0;     // true depth range of the bin
  long pixels = 0;               // GT-valid pixels in the bin
  long returned = 0;             // of which with an output disparity
  double outlier_rate = 0;       // |Δd| > 2 px among returned
  double rms_error_m = 0;        // RMS of Z − Z_true over returned non-outliers
  double model_sigma_m = 0;      // σZ = Z²σd/(fB) at the bin's RMS true depth
  double rms_disparity_px = 0;   // RMS of Δd over returned non-outliers
};
std::vector<RangeBin> DepthErrorByRange(const cv::Mat1f& disparity, const cv::Mat1f& gt_depth,
                                        const CameraModel& camera, double sigma_disparity_px,
                                        const std::vector<double>& edges_m);

// A DEM against a reference DEM on the same grid (e.g. the DEM of the
// ground-truth depth map, see TruthDem).
struct DemScore {
  int truth_cells = 0;           // cells with a reference height
  int common_cells = 0;          // of which with a height in the DEM
  int extra_cells = 0;           // DEM cells without a reference height
  double coverage = 0;           // common / truth
  double median_abs_dh_m = 0;    // over common cells
  double p95_abs_dh_m = 0;
  double bias_m = 0;             // mean Δh
  int flat_cells = 0;            // common cells where the reference is near-flat
  double rmse_flat_m = 0;        // RMS Δh over near-flat cells
};
// Near-flat: reference spread <= flat_max_spread_m and slope (central
// differences of the reference mean) <= flat_max_slope.
DemScore ScoreDem(const LocalDem& dem, const LocalDem& truth, double flat_max_spread_m = 0.02,
                  double flat_max_slope = 0.2);

// The DEM of a ground-truth planar depth map (left camera) on `grid`, with
// the same depth limits as the stereo cloud.
LocalDem TruthDem(const cv::Mat1f& gt_depth, const CameraModel& camera,
                  const Pose3& frame_from_camera, const Georef& grid, const std::string& frame,
                  const CloudOptions& cloud_options, int min_count);

}  // namespace alper::stereo
