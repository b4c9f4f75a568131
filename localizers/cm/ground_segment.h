#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/raster.h"
#include "alper/core/rng.h"
#include "alper/localizers/common/landmarks.h"

namespace alper::cm {

// Ground segment of CM: the orbital landmark network, picked before the
// traverse in the orbital orthoimage. Two sources write the same landmarks
// (and landmark file, localizers/common/landmarks.h):
//  (a) a simulated operator, who picks from the ground-truth catalogue the
//      rocks large enough to be seen, with a click error and a share of
//      missed and spurious picks;
//  (b) an automatic detector of the rock + cast-shadow pattern in the
//      orthoimage, given the orbital sun (beyond the paper, whose CM needs an
//      operator).

struct SimulatedOperatorOptions {
  double min_diameter_m = 0.2;     // smallest rock the operator sees (m; 0.8 px at 0.25 m/px)
  double click_sigma_px = 1.0;     // click error, 1-sigma per axis (orthoimage px)
  double miss_rate = 0.1;          // share of the visible rocks not picked
  double spurious_rate = 0.05;     // spurious picks, as a share of the true picks, anywhere in the image
  double declared_sigma_px = 1.0;  // uncertainty written in the landmark file (px)
  double border_px = 2.0;          // no pick closer to the image edge (px)
  void Check() const;
};

// Picks over the extent of `ortho` (its georef). Ids: the catalogue id for a
// rock, 1e9 + k for the k-th spurious pick. Deterministic given the rng.
std::vector<loc::OrbitalLandmark> SimulateOperatorPicks(const std::vector<Rock>& catalogue, const Georef& ortho,
                                                        const SimulatedOperatorOptions& options, Rng& rng);

struct OrbitalRockDetectorOptions {
  // Dark pattern of a rock (its shaded side and cast shadow, elongated away
  // from the sun) on the black top-hat of the image; scales cover 0.3 - 1 m
  // rocks at 0.25 m/px.
  std::vector<double> scales_px = {0.7, 1.1, 1.7};  // blob sigma across the shadow (px)
  double shadow_length_ratio = 0.5;  // extra elongation along the anti-sun direction (x sigma)
  double background_window_px = 7;   // structuring element of the top-hat (px): larger than a rock + shadow
  double min_contrast_sigmas = 4.0;  // detection threshold: response / robust noise of the response
  double min_darkness = 0.04;        // and mean relative darkness under the kernel (0.04: 4 % below the background)
  double nms_radius_px = 2.5;        // non-maximum suppression radius (px)
  double rock_offset_ratio = 0.8;    // the dark centroid lies this many sigmas beyond the rock centre
  double declared_sigma_px = 1.5;    // uncertainty written for each detection (px)
  int max_detections = 100000;
  void Check() const;
};

struct OrbitalRockDetection {
  loc::OrbitalLandmark landmark;
  double response_sigmas = 0;  // detection strength
  double scale_px = 0;         // scale that fired
};

struct OrbitalRockDetectorReport {
  int peaks = 0, detections = 0;
  double noise = 0;      // robust sigma of the response
  double ms = 0;
  std::string message;   // empty, or why nothing was detected
};

// `ortho` is the 16-bit orthoimage; `info` its georef and sun. Ids are 1..N in
// order of decreasing strength.
std::vector<OrbitalRockDetection> DetectOrbitalRocks(const cv::Mat1w& ortho, const OrthoInfo& info,
                                                     const OrbitalRockDetectorOptions& options,
                                                     OrbitalRockDetectorReport* report = nullptr);

}  // namespace alper::cm
