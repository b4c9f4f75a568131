#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "alper/core/pose.h"
#include "alper/core/rng.h"

namespace alper::loc {

// What every localiser (TPT, CM, DICOR) sees of one acquisition. The rover
// does not know its true pose: it has the noisy input pose (odometry driven
// from a noisy initial pose) and how uncertain that is. Attitude (roll,
// pitch) is known from the IMU, so stereo products are expressed in the
// level rover frame L (see docs/architecture.md) and only (x, y, yaw) is
// estimated.
//
// The odometry's error model behind the covariance, as the rover believes it.
// A systematic drift's error grows with the square of the distance driven,
// while the error between two instants a distance D apart grows only with D:
// a localiser that maps in the odometry frame (CM) needs the parts apart,
// which the covariance alone cannot tell.
struct OdometryErrorModel {
  bool known = false;              // false: only the covariance is known
  double random_var_xy = 0;        // random-walk variance accumulated since the run started (m^2 per axis)
  double random_var_yaw = 0;       // ... of the heading (rad^2)
  double scale_sigma = 0;          // systematic scale error (fraction of the distance driven, 1 sigma)
  double heading_rate_sigma = 0;   // systematic heading drift (rad per m driven, 1 sigma)
};

struct LocalizerInput {
  int frame = 0;                   // dataset frame index
  double t = 0;                    // s
  Pose2 world_from_rover;          // the noisy input pose (x, y, yaw) of frame L
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // of (x m, y m, yaw rad)
  double distance_m = 0;           // driven since the run started
  OdometryErrorModel odometry;     // the parts of the covariance's growth
};

// The answer to one acquisition. `estimated` false carries the reason: no
// estimate is better than a wrong one.
struct LocalizerEstimate {
  int frame = 0;
  bool estimated = false;
  std::string reason;              // why not, when !estimated ("too few landmarks: 2 < 3")
  bool degraded = false;           // an estimate flagged as weak (e.g. TPT with 2 tie-points)
  Pose2 world_from_rover;          // the estimate
  bool has_yaw = true;             // false: the yaw is the input's (DICOR with a certain input heading)
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // of (x, y, yaw)
  int inliers = 0;                 // matched landmarks / valid samples
  double score = 0;                // method-specific quality (ZNCC, inlier ratio)
};

// One run of a localiser along a sub-segment: frames are given in order.
class Localizer {
 public:
  virtual ~Localizer() = default;
  virtual LocalizerEstimate Process(const LocalizerInput& input) = 0;
};

// The ground-segment noise of one run, from a campaign's noise
// configuration: the operator's click errors. Methods without an operator
// (DICOR, dead reckoning) ignore it.
struct GroundNoise {
  double feature_noise_px = 0;  // σ per axis of the clicks on the rover image (px)
  double orbital_noise_px = 0;  // σ per axis of the clicks on the orbital orthoimage (orbital px)
};

// Holds the noise-independent work of one (dataset, method, options): stereo
// products, per-frame rock candidates, per-frame orthoimages. Built once,
// then shared read-only by all runs (and threads) of a campaign.
class LocalizerFactory {
 public:
  virtual ~LocalizerFactory() = default;
  virtual std::string method() const = 0;  // "tpt", "cm", "dicor"
  // A new run. `rng` draws the run's ground-segment noise (operator clicks,
  // missed picks); it is the run's own stream, so runs are reproducible
  // whatever the thread or shard.
  virtual std::unique_ptr<Localizer> NewRun(int first_frame, Rng& rng) const = 0;
  // A new run with the ground-segment noise of the run's noise
  // configuration (campaigns, alper localize). By default the method's own
  // (NewRun above): a method with an operator (TPT) overrides it.
  virtual std::unique_ptr<Localizer> NewRun(int first_frame, Rng& rng,
                                            const GroundNoise& noise) const {
    (void)noise;
    return NewRun(first_frame, rng);
  }
};

}  // namespace alper::loc
