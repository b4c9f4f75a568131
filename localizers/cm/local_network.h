#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "alper/core/pose.h"
#include "alper/localizers/cm/rock_extraction.h"
#include "alper/localizers/common/localizer.h"

namespace alper::cm {

// The local landmark network (paper section 3.2, "Local network update"):
// rocks extracted from the rover DEMs, placed in the odometry frame O (the
// frame of the noisy input poses), with uncertainties that grow with the
// distance driven since each was last seen. Re-observations are merged;
// landmarks too uncertain relative to the rover are removed.
//
// Uncertainty bookkeeping: the odometry error accumulated between two
// instants is modelled by two "variance clocks" that only grow, V (position,
// m^2 per axis) and W (heading, rad^2), plus a systematic part b * distance.
// A landmark remembers the clocks when it was last seen, so that the relative
// variance of two landmarks, or of a landmark and the current rover, is the
// difference of their clocks (a random walk) plus the systematic term.
// When the input states its odometry error model (loc::OdometryErrorModel),
// the clocks follow its random-walk parts and the systematic term its scale
// and heading-drift rates: over D metres driven between two observations a
// drift displaces by (b + scale) D + heading_rate D^2 / 2 and turns by
// heading_rate D, however far the rover drove before (the absolute error's
// growth, which use_input_covariance reads, is no measure of it).

struct OdometryDriftModel {
  double position_sigma_per_sqrt_m = 0.03;  // random-walk position error per axis (m per sqrt(m))
  double systematic_per_m = 0.005;          // systematic position error (m per m driven)
  double heading_sigma_per_sqrt_m = 0.003;  // random-walk heading error (rad per sqrt(m))
  // When the input does not state its odometry error model: let the clocks
  // follow the growth of the input pose covariance (whichever grows faster),
  // less the part its heading uncertainty explains.
  bool use_input_covariance = true;
  void Check() const;
};

struct LocalNetworkOptions {
  OdometryDriftModel drift;
  double merge_gate_sigmas = 3.0;     // a re-observation is within this many sigmas (per axis)
  double merge_min_radius_m = 0.25;   // and always accepted within this distance (m)
  double merge_max_radius_m = 1.0;    // and never beyond (m)
  int min_observations = 3;           // observations before a landmark is used for matching
  double unconfirmed_timeout_m = 1.5; // an unconfirmed landmark not seen again within this distance is dropped,
  double unconfirmed_timeout_steps = 2.2;  // or within this many of the longest step between two acquisitions
                                           // so far, if longer (panoramas 1.5-2 m apart: one missed, not dropped)
  double max_relative_sigma_m = 1.2;  // landmarks more uncertain than this relative to the rover are dropped
  int max_landmarks = 80;             // beyond, the least recently seen are dropped
  // Rock extraction often splits a rock into several blobs (lit face, shadowed
  // side, plane-cell seams): on cm_nominal 36 % of the rock-frames give 2-4
  // candidates, 0.15-0.8 m apart, while candidates of distinct rocks are
  // >= 0.67 m apart. Candidates of one frame closer than this are fused into
  // one (area-weighted centroid, the union's extent), and two landmarks closer
  // than this are merged: one rock is one landmark (0: off).
  double fragment_radius_m = 0.6;
  // Each acquisition's step error estimated from the landmarks it sees again
  // (at least correction_min_pairs of them), its predicted growth as the
  // prior: the map moves by its inverse, and the clocks grow by what remains
  // uncertain of the step. Under a random walk of 5-15 cm per step the
  // network then holds together as the rocks measure it, not as the
  // odometry drifted.
  bool correct_steps = true;
  int correction_min_pairs = 3;
  void Check() const;
};

struct LocalLandmark {
  int id = 0;                              // unique within the run
  Eigen::Vector2d point_in_odom = Eigen::Vector2d::Zero();  // m
  double measurement_var = 0;              // m^2 per axis, at the last observation
  double clock_var = 0;                    // position clock V at the last observation (m^2)
  double clock_heading_var = 0;            // heading clock W at the last observation (rad^2)
  double odometer_m = 0;                   // distance driven at the last observation (m)
  double first_odometer_m = 0;             // ... at the first observation (m)
  double lever_m = 0;                      // range from the rover at the last observation (m)
  int observations = 0;
  double diameter_m = 0, height_m = 0;     // running means
  bool counted = false;                    // already counted by LocalNetwork::MarkUsed
};

struct LocalNetworkUpdateReport {
  int candidates = 0, merged = 0, created = 0, removed = 0;
  int landmarks = 0, confirmed = 0;
  bool corrected = false;    // the step was corrected from re-observed landmarks
  double correction_m = 0;   // by this much (m)
  double ms = 0;  // wall-clock time of the update (ms)
};

// A consistent view of the confirmed landmarks for matching: positions in O
// and the variances matching needs.
struct LocalConstellation {
  std::vector<Eigen::Vector2d> points;     // in O (m)
  std::vector<LocalLandmark> landmarks;    // same order
  Pose2 odom_from_rover;                   // current input pose
  double clock_var = 0, clock_heading_var = 0, odometer_m = 0;  // now
  double systematic_per_m = 0;
  double scale_sigma = 0, heading_rate_sigma = 0;  // of the input's odometry error model (0: unknown)
  // How each landmark moves in O, relative to the current rover pose, when
  // the odometry driven since its last observation is corrected by a scale
  // error s and a heading drift w (rad/m): columns d point / d s and
  // d point / d w, same order as `points` (filled when the drift is known).
  std::vector<Eigen::Matrix2d> drift_jacobian;
  size_t size() const { return points.size(); }
  bool HasDrift() const { return scale_sigma > 0 || heading_rate_sigma > 0; }
  // Variance (m^2 per axis) of the vector between landmarks i and j.
  double PairVariance(int i, int j) const;
  // Variance (m^2 per axis) of landmark i relative to the current rover pose;
  // without the stated scale and heading drift: what remains once matching
  // has estimated them.
  double RoverVariance(int i) const;
  double RoverVarianceWithoutDrift(int i) const;
};

class LocalNetwork {
 public:
  explicit LocalNetwork(const LocalNetworkOptions& options = {});

  // One acquisition: advance the clocks to `odometer_m`, place the candidates
  // (in the level rover frame L of the pose `odom_from_rover`) in O, merge,
  // create, remove. `input_covariance` is the input pose covariance (x, y,
  // yaw), used when drift.use_input_covariance.
  void Update(const Pose2& odom_from_rover, const Eigen::Matrix3d& input_covariance, double odometer_m,
              const std::vector<RockCandidate>& candidates, LocalNetworkUpdateReport* report = nullptr);
  // The same from a localiser input: its pose, covariance, distance driven
  // and, where known, its odometry error model.
  void Update(const loc::LocalizerInput& input, const std::vector<RockCandidate>& candidates,
              LocalNetworkUpdateReport* report = nullptr);

  const std::vector<LocalLandmark>& landmarks() const { return landmarks_; }
  int NumConfirmed() const;
  // Confirmed landmarks created since the last call of MarkUsed().
  int NumNewConfirmed() const;
  void MarkUsed();
  LocalConstellation Constellation() const;
  void Clear();

 private:
  double RoverVariance(const LocalLandmark& l) const;
  struct Pair {
    double m2;
    int cand, lm;
  };
  void CorrectStep(const std::vector<RockCandidate>& candidates, const std::vector<Eigen::Vector2d>& cand_pts,
                   std::vector<Pair>* chosen, std::vector<char>* cand_used, LocalNetworkUpdateReport* rep);
  // Update's steps: the clocks advanced to the input; candidates paired
  // with landmarks; pairs merged and the unpaired candidates made new
  // landmarks; landmarks one rock apart fused; the stale, uncertain and
  // surplus ones removed.
  void AdvanceClocks(const loc::LocalizerInput& input);
  std::vector<Pair> Associate(const std::vector<RockCandidate>& candidates, const std::vector<Eigen::Vector2d>& cand_pts,
                              std::vector<char>* cand_used) const;
  void MergeAndCreate(const std::vector<RockCandidate>& candidates, const std::vector<Eigen::Vector2d>& cand_pts,
                      const std::vector<Pair>& chosen, const std::vector<char>& cand_used, LocalNetworkUpdateReport* rep);
  void FuseNearby(LocalNetworkUpdateReport* rep);
  void Prune(LocalNetworkUpdateReport* rep);
  LocalNetworkOptions options_;
  std::vector<LocalLandmark> landmarks_;
  int next_id_ = 0;
  bool started_ = false;
  double clock_var_ = 0, clock_heading_var_ = 0, odometer_m_ = 0;
  double step_var_ = 0, step_heading_var_ = 0;  // the clocks' growth at this acquisition
  double longest_step_m_ = 0;  // between two acquisitions so far (kept by Clear: the data's spacing)
  Eigen::Matrix3d last_input_cov_ = Eigen::Matrix3d::Zero();
  loc::OdometryErrorModel last_odometry_;
  // The input poses so far, with the distance driven at each: the path the
  // drift Jacobians re-integrate.
  std::vector<std::pair<double, Pose2>> path_;
  Pose2 odom_from_rover_;
};

}  // namespace alper::cm
