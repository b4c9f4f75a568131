#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/localizers/tpt/options.h"

namespace alper::tpt {

// The appearance of a visual feature: patches of the image where it was last
// anchored, one per pyramid level, centred (sub-pixel) on it, wide enough to
// be magnified or reduced by the range ratio (the MER visual target tracker,
// paper reference [13]).
struct FeatureTemplate {
  std::vector<cv::Mat1f> patches;  // [k]: level k, (2 P_k + 1)² grey levels
  std::vector<int> half_px;        // [k]: template half-side h_k at level k (px of level k)
  double range_m = 0;              // camera depth of the feature when anchored (m)
  int frame = -1;                  // frame of the anchor image
  bool empty() const { return patches.empty(); }
};

// Template half-side at pyramid level k: max(min_template_half_px, template_half_px >> k).
int TemplateHalf(const TrackerOptions& options, int level);

// Cuts the patches of a feature at `pixel` (level-0 px) of `pyramid`.
FeatureTemplate MakeTemplate(const std::vector<cv::Mat1b>& pyramid, const Eigen::Vector2d& pixel,
                             double range_m, int frame, const TrackerOptions& options);

// The template of level k magnified by `scale` (> 1: the feature looks
// bigger, the rover came closer): (2 h_k + 1)² grey levels.
cv::Mat1f ScaledTemplate(const FeatureTemplate& t, int level, double scale);

// Grey-level standard deviation of the level-0 template area (DN).
double TemplateContrast(const FeatureTemplate& t);

struct TrackRequest {
  const FeatureTemplate* feature = nullptr;
  Eigen::Vector2d predicted_pixel = Eigen::Vector2d::Zero();  // level-0 px
  double predicted_range_m = 0;                              // camera depth (m)
};

struct TrackResult {
  bool found = false;
  std::string reason;          // why not: "low correlation 0.52 < 0.70", "ambiguous ..."
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // level-0 px, sub-pixel
  double zncc = -1;            // full-resolution score of the match
  double second_zncc = -1;     // best distinct peak of the coarse search
  double scale = 1;            // magnification applied to the template
};

// Relocates one feature: brute-force ZNCC (cv::TM_CCOEFF_NORMED: zero-mean,
// normalised, so insensitive to gain and offset of the illumination) over
// search_radius_px / 2^L around the prediction at the coarsest level L, then
// refinement by ±refine_radius_px at each finer level, a parabola at level 0.
TrackResult TrackFeature(const std::vector<cv::Mat1b>& pyramid, const TrackRequest& request,
                         const TrackerOptions& options);

// Multi-target tracking: every request against the same image.
std::vector<TrackResult> TrackFeatures(const std::vector<cv::Mat1b>& pyramid,
                                       const std::vector<TrackRequest>& requests,
                                       const TrackerOptions& options);

}  // namespace alper::tpt
