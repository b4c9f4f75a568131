#pragma once

#include <vector>

#include <Eigen/Core>

#include "alper/core/dataset.h"
#include "alper/core/rng.h"
#include "alper/localizers/tpt/options.h"
#include "alper/localizers/tpt/tie_points.h"

namespace alper::tpt {

// The simulated operator of the ground segment. From the ground truth (rock
// catalogue, poses, calibration, depth map) it knows which rocks are visible
// in the first left image and from orbit; it picks some as tie-points and
// clicks them with noise, and lists isolated orbital landmarks along the
// planned path (the ground-truth path from the first frame on).

// Click noise of one run (the campaign's NoiseConfig.feature_noise_px and
// orbital_noise_px).
struct OperatorNoise {
  double feature_noise_px = 10;  // σ per axis on the rover image (px)
  double orbital_noise_px = 1;   // σ per axis on the orbital orthoimage (orbital px)
};

// A rock visible in a frame's left image.
struct VisibleRock {
  Rock rock;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // true projection of its centre at mid-height
  double range_m = 0;   // horizontal distance from the left camera (m)
  double size_px = 0;   // projected diameter (px)
};

// A salient ground point visible in a frame's left image.
struct VisibleGround {
  long long id = 0;                                 // kGroundIdBase + its orthoimage pixel index
  Eigen::Vector2d point_in_world = Eigen::Vector2d::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // true projection
  double saliency = 0;                              // orthoimage corner strength
};
constexpr long long kGroundIdBase = 1000000000000LL;

// What the operator can choose from at a frame; noise-free, computed once per
// first frame and shared by the runs.
struct OperatorCandidates {
  int frame = -1;
  std::vector<VisibleRock> tie_candidates;  // visible, unoccluded, big enough, in range
  std::vector<VisibleGround> ground_candidates;  // most salient first (max_ground_points > 0)
  std::vector<Rock> orbital_candidates;     // along the planned path, by distance along it
};

// Rocks of at least min_diameter_m, at most one per min_separation_m (the
// bigger kept), that are visible in the left image of `frame` (the GT depth
// at the projected centre is the rock's, within occlusion_tolerance_m) or lie
// within corridor_m of the path from `frame` on.
OperatorCandidates FindOperatorCandidates(const Dataset& dataset, int frame,
                                          const OperatorOptions& options);

// Picks num_tie_points of the candidates spread over the ground (farthest-
// point order from a random first pick, drawn from `rng`), completes them
// with the most salient ground points (max_ground_points), clicks them with
// noise, and adds the other candidates as isolated orbital landmarks (up to
// max_orbital_landmarks), all with orbital click noise. Ids are the rocks'.
// The stated sigmas are the noise levels (sigma_px; sigma_m = orbital noise
// in metres, at least a quarter of an orbital pixel).
TiePointSet SimulateOperator(const OperatorCandidates& candidates, double orbital_resolution_m,
                             const OperatorOptions& options, const OperatorNoise& noise, Rng& rng);

}  // namespace alper::tpt
