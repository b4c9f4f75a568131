#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/raster.h"
#include "alper/localizers/dicor/mosaic.h"

namespace alper::dicor {

// The pre-processed orbital orthoimage as a two-level pyramid, with integral
// images of values and squares so that the orbital mean and std under any
// sample cost four look-ups (paper 3.3, "sample-based ZNCC").
class OrbitalReference {
 public:
  struct Level {
    int factor = 1;           // orbital px per level px
    double resolution_m = 0;  // m
    cv::Mat1f image;          // pre-processed
    cv::Mat1d sum, sqsum;     // integral images, (rows + 1) x (cols + 1)
    // The variance under every window_px x window_px window (element (r, c):
    // the window at row r, column c), from the integral images: what the
    // coarse search's every sample at every shift divides by, looked up
    // instead of recomputed (empty: computed per sample).
    int window_px = 0;
    cv::Mat1d window_var;
    cv::Mat1d window_sd;  // its square root, element by element
  };
  OrbitalReference() = default;
  // `preprocessed` is the pre-processed orbital orthoimage on `georef`;
  // with coarse_sample_px > 0 the coarse level keeps the variance under
  // windows of that size.
  OrbitalReference(const cv::Mat1f& preprocessed, const Georef& georef, int coarse_factor,
                   int coarse_sample_px = 0);
  const Georef& georef() const { return georef_; }
  const Level& fine() const { return fine_; }
  const Level& coarse() const { return coarse_; }
  int coarse_factor() const { return coarse_.factor; }

 private:
  Georef georef_;
  Level fine_, coarse_;
};

// How the mosaic is matched against the orbital orthoimage.
struct SearchOptions {
  int coarse_factor = 2;               // orbital px per coarse px (0.5 m at 0.25 m)
  int sample_px = 8;                   // px, side of a fine-level sample (2 m)
  int coarse_sample_px = 6;            // px, side of a coarse-level sample (3 m)
  double min_sample_valid = 0.7;       // fraction of a sample's pixels that must be valid
  double min_sample_std = 0.25;        // pre-processed units (the image's global std is 1):
                                       // a sample with less is too little textured
  double min_orbital_std = 0.45;       // the same for the orbital patch under a sample (a patch
                                       // of pure noise reads 1 / preprocess.noise_floor = 0.4)
  int min_samples = 6;                 // samples needed for a score
  int min_mosaic_samples = 20;         // textured full-resolution samples the mosaic needs before
                                       // a match is tried (80 m^2, about one acquisition)
  double min_sample_fraction = 0.6;    // of the samples, textured in the orbital map at a shift
  int num_candidates = 5;              // coarse peaks searched at full resolution
  double candidate_separation_m = 1.5; // m, between two coarse candidates
  int refine_radius_px = 2;            // fine px searched around a candidate's coarse cell

  std::string Check() const;  // empty when valid
};

// Score-map analysis (paper 4.3.3's proposed improvement): how sharp and
// distinct the optimum is, and a covariance from its shape.
struct AnalysisOptions {
  double min_peak_score = 0.35;        // mean ZNCC at the fine optimum (decoys of the train scenes:
                                       // chance optima up to 0.34; true ones from 0.37; docs/dicor.md)
  double min_distinctness = 0.1;       // (peak - second peak) / (peak - median), full resolution
  double min_margin_t = 2.0;           // paired t statistic of the per-sample ZNCC of the winner
                                       // over the runner-up
  double lobe_level = 0.5;             // the main lobe: cells above median + level (peak - median)
  double max_lobe_area_m2 = 4.0;       // m^2, area of the main lobe (a spread optimum is larger)
  double max_sigma_m = 0.75;           // m, largest std of the covariance
  double covariance_scale = 0.1;       // calibration factor of the curvature term (docs/dicor.md)
  double lobe_covariance_scale = 0.02; // share of the main lobe's second moments in the covariance
  double min_sigma_m = 0.05;           // m, floor of the stds (mosaic distortion, grid)

  std::string Check() const;  // empty when valid
};

struct ScoreAnalysis {
  double peak_score = 0;          // fine level, mean ZNCC
  double interpolated_peak = 0;   // the 3 x 3 quadratic's value at the sub-pixel optimum
  double coarse_peak = 0;         // coarse level, at the winner
  double second_peak = 0;         // fine level, best other refined candidate (> candidate
                                  // separation away); the median when there is none
  Eigen::Vector2d second_offset_m = Eigen::Vector2d::Zero();  // from the winner
  double coarse_second_peak = 0;  // coarse level, best local maximum outside the main lobe
  double median = 0;              // coarse map
  double distinctness = 0;        // (peak_score - second_peak) / (peak_score - median)
  double margin_t = 0;            // paired t of per-sample ZNCC, winner - runner-up (inf: none)
  double lobe_area_m2 = 0;        // main lobe
  double lobe_elongation = 1;     // sqrt of the ratio of its second moments' eigenvalues
  Eigen::Matrix2d lobe_moments = Eigen::Matrix2d::Zero();  // m^2, its second moments (x, y)
  bool at_border = false;         // the winner touches the search-window border
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // m^2, of (x, y)
  double max_sigma_m = 0;
  std::string reject_reason;      // empty: accepted
};

// What MatchMosaic did and found.
struct MatchReport {
  bool found = false;          // a best shift exists (it may still be rejected)
  std::string reason;          // why not found
  double window_x_m = 0, window_y_m = 0;  // requested half-sizes
  bool window_clipped = false; // the orbital map's edge cut the window
  int fine_samples = 0, coarse_samples = 0;
  int coarse_shifts = 0, fine_shifts = 0;  // scores computed
  Eigen::Vector2d shift_m = Eigen::Vector2d::Zero();  // to add to the mosaic's placement (W)
  ScoreAnalysis analysis;
  double coarse_s = 0, refine_s = 0, analysis_s = 0;  // s, wall time per step
  cv::Mat1f coarse_map;        // coarse scores over the window (NaN: none), for diagnostics
  Eigen::Vector2i coarse_map_origin = Eigen::Vector2i::Zero();  // coarse shift of element (0, 0)
};

// The coarse pyramid level of a mosaic: block means of its valid pixels (a
// coarse pixel is valid when half its block is), on the orbital coarse grid.
struct CoarseMosaic {
  int col0 = 0, row0 = 0;  // coarse orbital pixel of pixel (0, 0)
  cv::Mat1f image;         // 0 where invalid
  cv::Mat1b valid;         // 255 = valid
};
CoarseMosaic MakeCoarseMosaic(const Mosaic& mosaic, int factor);
// `mosaic` turned by `yaw` (rad, counter-clockwise) about the world point
// `center`, resampled bilinearly (over valid neighbours) on the coarse grid.
CoarseMosaic TurnCoarseMosaic(const CoarseMosaic& mosaic, const OrbitalReference& orbital,
                              const Eigen::Vector2d& center, double yaw);

// The coarse search alone, over the whole window: what the heading search
// screens its turns with before matching the best at full resolution.
struct CoarseScreen {
  bool found = false;
  std::string reason;  // why not found
  double peak = 0;     // best coarse score
  double median = 0;   // median of the coarse map
  Eigen::Vector2d shift_m = Eigen::Vector2d::Zero();  // of the best coarse cell
  int samples = 0, shifts = 0;
};
bool ScreenMosaic(const SearchOptions& search, const OrbitalReference& orbital,
                  const CoarseMosaic& mosaic, double window_x_m, double window_y_m,
                  CoarseScreen* screen);

// Finds the translation of `mosaic` on the orbital map within +-window_x_m,
// +-window_y_m of where it was placed: coarse grid search, several candidates
// refined at full resolution, sub-pixel fit of the winner, then score-map
// analysis. Returns report.found.
bool MatchMosaic(const SearchOptions& search, const AnalysisOptions& analysis,
                 const OrbitalReference& orbital, const Mosaic& mosaic, double window_x_m,
                 double window_y_m, MatchReport* report);

}  // namespace alper::dicor
