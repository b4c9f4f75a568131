#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "alper/core/dataset.h"
#include "alper/core/rng.h"
#include "alper/localizers/common/localizer.h"

namespace alper::campaign {

// One noise configuration of a campaign (the paper's section 4.2 knobs).
struct NoiseConfig {
  double initial_offset_m = 0;     // magnitude of the initial position error, random direction
  double initial_heading_deg = 0;  // magnitude of the initial heading error, random sign
  double step_error_m = 0;         // RMS position error added to each acquisition step
  double step_heading_deg = 0;     // σ of the heading error added to each step
  // Systematic odometry drift, as wheels and a gyro drift (the generator's
  // scene.odometry keys): each step's length scaled by 1 ± this %, and its
  // heading turned by ± this per metre; one sign per run for each.
  double scale_error_pct = 0;
  double heading_drift_deg_per_m = 0;
  double feature_noise_px = 0;     // operator click noise on rover images (TPT)
  double orbital_noise_px = 0;     // operator click noise on the orbital image (TPT, CM)

  std::string Label() const;       // "off=10m hdg=5deg step=0.15m/0deg feat=0px" (+ " scale=3% drift=0.1deg/m")
  nlohmann::json ToJson() const;
  static NoiseConfig FromJson(const nlohmann::json& j, const std::string& where);
};

// The noisy input poses of a run along frames [first, last] of a dataset:
// the ground truth with the initial error applied at `first`, then the true
// increments, each with the systematic drift and its own step error (as dead
// reckoning accumulates). `inputs[i]` is the input pose of frame first + i.
struct NoisyTrajectory {
  std::vector<loc::LocalizerInput> inputs;
  std::vector<Pose2> truth;        // ground truth (x, y, yaw) per frame
};

// The odometry's drift model as the rover believes it (the generator's
// scene.odometry keys): the input covariance grows with it when the
// increments are the odometry's, so that a localiser's search window and
// relative uncertainties cover the drift actually applied.
struct OdometryBelief {
  double scale_error_pct = 0;              // systematic scale error, % of the distance
  double heading_drift_deg_per_m = 0;      // systematic heading drift
  double position_noise_m_per_sqrt_m = 0;  // random walk per axis
  double heading_noise_deg_per_sqrt_m = 0; // random walk
};
// From a dataset manifest's scene.odometry (zeros for the keys it lacks).
OdometryBelief OdometryBeliefOf(const Dataset& dataset);
// The position (per axis) and heading variances `belief` gives after
// `distance_m` driven: systematic terms as 1-sigma at the distance (scale x d
// + drift x d^2 / 2 in position, drift x d in heading), random walks as
// variance per metre.
Eigen::Vector2d OdometryVariance(const OdometryBelief& belief, double distance_m);

// With `odometry` (a dataset's odometry.csv), the increments are the
// odometry's instead of the truth's: the generator's drift model (scale
// error, heading drift) then drives the input, plus the configuration's
// drift and step error; the input covariance adds `belief`'s variance
// (OdometryVariance). The configuration's own systematic drift enters the
// covariance the same way.
NoisyTrajectory MakeNoisyTrajectory(const std::vector<FramePose>& ground_truth, int first,
                                    int last, const NoiseConfig& noise, Rng& rng,
                                    const std::vector<FramePose>* odometry = nullptr,
                                    const OdometryBelief& belief = {});

// Frames of a random sub-segment whose driven length is drawn in
// [min_length_m, max_length_m]; the whole trajectory when it is shorter.
std::pair<int, int> PickSubSegment(const std::vector<FramePose>& ground_truth, double min_length_m,
                                   double max_length_m, Rng& rng);

}  // namespace alper::campaign
