#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "alper/stereo/options.h"

namespace alper::tpt {

// Options of the TPT localiser (paper section 3.1, docs/tpt.md). Every member
// has a default and a unit; Check() throws alper::Error naming the member.

// The simulated operator of the ground segment: picks tie-points (a rock seen
// in the orbital orthoimage and in the rover's first left image) and isolated
// orbital landmarks from the ground truth, with click noise.
struct OperatorOptions {
  int num_tie_points = 5;            // tie-points picked in the first image
  int max_orbital_landmarks = 200;   // isolated orbital landmarks (orbital only), at most
  double feature_noise_px = 10;      // σ per image axis of the click on the rover image (px)
  double orbital_noise_px = 1;       // σ per axis of the click on the orthoimage (orbital px)
  double min_diameter_m = 0.3;       // smallest rock an operator picks (m; 1.2 HiRISE px,
                                     // seen with its shadow, as CM's 30 cm)
  double min_range_m = 3;            // tie-points: horizontal distance from the camera (m)
  double max_range_m = 12;           // tie-points: ... at most (m)
  double image_margin_px = 24;       // tie-points: projected centre this far inside the image (px)
  double min_size_px = 12;           // tie-points: projected diameter at least (px)
  double occlusion_tolerance_m = 0.2;  // tie-points: GT depth may exceed the rock's by this (m)
  double min_separation_m = 0.5;     // rocks closer than this (edge to edge): only the bigger kept (m)
  double corridor_m = 15;            // isolated landmarks: within this of the planned path (m)
  // Where the first image holds fewer rocks than num_tie_points, the operator
  // adds salient ground points: corners of the orthoimage (crater rims,
  // shadow edges, small rocks) that are visible and contrasted in the image.
  int max_ground_points = 0;         // such points added at most (0: rocks only)
  double min_ground_saliency = 20;   // orthoimage corner strength, at least (the smaller
                                     // eigenvalue of the mean gradient tensor over 5x5 px,
                                     // (DN/px)² of an 8-bit image)
  double min_ground_contrast = 8;    // grey-level σ of the 21x21 px image area around it (DN)
  double ground_separation_m = 1.5;  // from each other and from the rock tie-points, at least (m)
  void Check() const;
};

// Multi-target tracking: brute-force ZNCC on an image pyramid, the template
// magnified by the predicted range ratio.
struct TrackerOptions {
  int pyramid_levels = 2;            // levels, full resolution included (1 = no pyramid)
  int template_half_px = 10;         // template half-side at full resolution (px)
  int min_template_half_px = 4;      // template half-side at coarse levels, at least (px)
  double search_radius_px = 32;      // search half-side around the prediction, full res. (px)
  int refine_radius_px = 2;          // search half-side at the finer levels (px of that level)
  int coarse_candidates = 3;         // distinct peaks of the coarsest level refined to level 0
  double min_zncc = 0.7;             // a match below this is lost
  double ambiguity_margin = 0.03;    // a second candidate (a template side away) within this
                                     // of the best: ambiguous
  double reanchor_scale = 1.3;       // template re-extracted when the range ratio leaves [1/x, x]
  double reanchor_zncc = 0.85;       // ... or when the score falls below this
  double max_jump_m = 0.6;           // a match whose 3D point is this far from the prediction
                                     // is rejected (m, horizontal)
  double min_range_m = 1.5;          // features nearer than this are dropped (m, camera z)
  double max_range_m = 30;           // ... farther than this (m, camera z)
  double tracking_sigma_px = 1.0;    // σ of a match per axis (px), for the covariances
  void Check() const;
};

// A local landmark from the disparity around a feature's pixel. The points of
// the (2w+1)² window are levelled by a robust ground plane; the connected
// blobs of points standing above it are rocks; the blob closest to the pixel
// in the image (or, when tracking, to where the landmark is expected on the
// ground) gives the landmark: the centroid of its top, moved away from the
// camera by centre_push (0: not moved). A window without a rock gives its
// median point.
struct MeasureOptions {
  int window_px = 20;                // half-side w of the window (px)
  double max_slope = 0.3;            // steepest ground plane accepted (dz per m)
  double min_protrusion_m = 0.06;    // a point this far above the ground plane is on a rock (m)
  int min_rock_points = 12;          // points of a blob to be a rock ...
  double min_rock_height_m = 0.08;   // ... and its top this far above the ground (not gravel)
  double closeness_sigma_px = 10;    // σ of the closeness weight (px) of a created feature's
                                     // spot; an operator's click uses its stated sigma_px
  double top_fraction = 0.4;         // the landmark: centroid of the blob's points at least this
                                     // fraction of its height above the ground (its top)
  double centre_push = 0;            // centroid moved away from the camera by this × the
                                     // top's lateral half-extent
  double sigma_disparity_px = 0.25;  // σ of a disparity (px)
  void Check() const;
};

// Local feature creation: an unpaired orbital landmark entering the field of
// view is projected with the current pose, the most contrasted area of a
// window sized by the pose uncertainty becomes a new visual feature.
struct CreationOptions {
  bool enabled = true;
  double min_range_m = 3;            // create when the landmark's predicted range is within (m)
  double max_range_m = 12;           // ... (m, horizontal)
  double window_sigmas = 2.5;        // half-axes of the search window in σ of the prediction
  double min_window_px = 10;         // search half-side at least (px)
  double max_window_px = 100;        // ... at most; a wider prediction is not searched (px)
  double min_contrast = 6;           // grey-level σ of the template area, at least (DN)
  int candidates = 3;                // most contrasted spots measured; the rock nearest to the
                                     // landmark among them is taken
  double landmark_height_m = 0.2;    // assumed height of a landmark's centre above the DTM (m)
  double max_offset_sigmas = 2;      // back-projected point within this many σ of the landmark
  double max_gate_m = 1.0;           // no creation where the pose places the landmark's rock
                                     // less well: this many σ of it span more (m)
  double created_sigma_m = 0.15;     // σ per axis of a created landmark's identity (m)
  int max_features = 12;             // features tracked at once, at most
  int max_new_per_frame = 3;         // creations per acquisition, at most
  void Check() const;
};

// Pose estimation: least-squares 2D rigid fit of the local landmarks to the
// orbital ones.
struct PoseOptions {
  int estimate_every_frames = 1;     // estimate at frames first, first + k, first + 2k, ...
  int min_tie_points = 3;            // for a full estimate
  bool degraded_with_two = true;     // 2 tie-points give a fit, flagged degraded: it places the
                                     // features created after it
  bool report_degraded = false;      // and it is answered as an estimate (heading a few degrees
                                     // off: not a fix a campaign should count)
  double outlier_probability = 0.999;  // χ²(2) quantile rejecting a tie-point of the fit
  double consistency_probability = 0.999;  // χ²(2n - 3) quantile beyond which the whole fit is
                                           // refused as inconsistent (0: never)
  double max_heading_sigma_deg = 4;  // a fit of 3 or more whose heading sigma exceeds this is
                                     // refused (deg; 0: never)
  double prior_probability = 0.9999; // χ²(3) quantile beyond which a fit (2 tie-points too) that
                                     // the input pose and its covariance cannot hold is refused
                                     // (0: never)
  double pair_sigmas = 4;            // a pair of landmarks whose local distance differs from the
                                     // orbital one by more σ is broken (constellation check)
  double landmark_extent_sigma_m = 0.1;   // σ per axis between a rock's centre and its
                                          // measured top (m)
  int click_hypotheses = 5;          // rocks read around each click, to choose from by the
                                     // distances between tie-points (orbital = local)
  double no_rock_cost = 9;           // prior cost of reading a click as no rock (χ² units)
  int reading_shortlist = 100;       // combinations of readings (best by those distances) among
                                     // which the rigid fit's χ² chooses; 1: the distances alone
  double click_radial_factor_max = 4;  // a click error moves the point along the ray by at most
                                       // this many times its lateral effect
  bool use_lost_landmarks = true;    // keep landmarks no longer seen in the fit ...
  double lost_max_distance_m = 10;   // ... up to this distance driven since last seen (m)
  double drift_per_m = 0.06;         // ... with σ growing by this per metre driven (m/m)
  bool propagate = false;            // between estimates, answer the last fix moved by odometry
                                     // (flagged degraded)
  void Check() const;
};

struct TptOptions {
  std::string tie_points_file;       // a tie-point file (docs/tpt.md); empty: simulated operator
  OperatorOptions operator_sim;      // JSON key "operator"
  TrackerOptions tracker;
  MeasureOptions measure;
  CreationOptions creation;
  PoseOptions pose;
  stereo::StereoOptions stereo;      // disparity source (stereo cache, DIR/derived/stereo/)

  void Check() const;
  nlohmann::json ToJson() const;
};

// Reads the keys present over the defaults. Unknown keys (at any level) and
// values of the wrong type are errors naming `source` and the key; the result
// is Check()ed.
TptOptions TptOptionsFromJson(const nlohmann::json& j, const std::string& source);

}  // namespace alper::tpt
