#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "alper/core/dataset.h"
#include "alper/core/raster.h"
#include "alper/core/rng.h"
#include "alper/localizers/common/localizer.h"
#include "alper/localizers/common/method.h"
#include "alper/localizers/common/rigid2d.h"
#include "alper/localizers/tpt/frame.h"
#include "alper/localizers/tpt/operator.h"
#include "alper/localizers/tpt/options.h"
#include "alper/localizers/tpt/tie_points.h"
#include "alper/localizers/tpt/tracker.h"

namespace alper::tpt {

// TPT, Tie-Point Tracking (paper section 3.1; docs/tpt.md). The ground
// segment gives tie-points (orbital landmark + visual feature in the first
// image) and isolated orbital landmarks; the board segment, at each
// acquisition, tracks the visual features (tracker.h), measures their local
// landmarks through the disparity in the odometry frame, fits the 2D rigid
// transform from the odometry frame to the world (x, y, yaw, with
// covariance), and creates visual features for the orbital landmarks that
// come into view.
//
// The odometry frame O is the frame of the input poses: a landmark measured
// at p_L in the level rover frame is at input_world_from_rover · p_L in O;
// the fit world_from_odometry then places the rover at
// world_from_odometry · input_world_from_rover.

// Counters of one run, for tests, benchmarks and the docs.
struct TptRunStats {
  int frames = 0;
  int estimates = 0;             // full estimates (>= min_tie_points)
  int degraded = 0;              // 2-tie-point estimates
  int propagated = 0;            // answers moved by odometry from the last fix
  int tracked = 0;               // successful feature relocations
  int lost = 0;                  // features dropped, by reason below
  std::map<std::string, int> lost_reasons;  // "low correlation", "ambiguous", ...
  std::string last_loss;         // the last loss in full ("low correlation 0.52 < 0.70")
  int created = 0;               // local features created from orbital landmarks
  int creation_attempts = 0;
  std::map<std::string, int> creation_failures;
  int outliers = 0;              // tie-points rejected by the fit
};

// One feature of a run, as the run sees it.
struct FeatureView {
  long long landmark_id = 0;
  bool from_operator = false;    // a tie-point of the ground segment (else created on board)
  bool lost = false;             // no longer tracked (kept as memory when use_lost_landmarks)
  int last_frame = -1;           // frame of the last successful observation
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();          // in that frame (px)
  Eigen::Vector3d point_in_odometry = Eigen::Vector3d::Zero();  // m (z: height in W)
  double zncc = 0;               // score of the last match (1 when created)
};

class TptFactory;

// One run along a sub-segment.
class TptLocalizer : public loc::Localizer {
 public:
  TptLocalizer(const TptFactory& factory, int first_frame, TiePointSet tie_points);
  ~TptLocalizer() override;
  loc::LocalizerEstimate Process(const loc::LocalizerInput& input) override;

  const TptRunStats& stats() const { return stats_; }
  const TiePointSet& tie_points() const { return tie_points_; }
  std::vector<FeatureView> features() const;
  // world_from_odometry of the last fit, when there was one.
  bool has_fix() const { return has_fix_; }
  const Pose2& world_from_odometry() const { return world_from_odom_; }

 private:
  struct Feature;
  struct Landmark {
    TiePoint point;
    bool paired = false;       // a tracked feature follows it
  };

  Pose2 BestPose(const loc::LocalizerInput& in, Eigen::Matrix3d* covariance) const;
  double RoverHeight(const Pose2& pose) const;
  void Start(const loc::LocalizerInput& in, const TptFrame& frame);
  void Track(const loc::LocalizerInput& in, const TptFrame& frame);
  loc::LocalizerEstimate Estimate(const loc::LocalizerInput& in);
  // Estimate's steps: the tie-points of the fit (features seen now, and
  // lost ones not too long ago) with their covariances; the features that
  // break the constellation dropped; the fit without its outliers.
  void CollectTies(const loc::LocalizerInput& in, std::vector<Feature*>* used,
                   std::vector<loc::Correspondence2d>* corr) const;
  void DropConstellationBreakers(const loc::LocalizerInput& in, std::vector<Feature*>* used,
                                 std::vector<loc::Correspondence2d>* corr);
  loc::Rigid2dFit FitWithoutOutliers(const loc::LocalizerInput& in, std::vector<Feature*>* used,
                                     std::vector<loc::Correspondence2d>* corr);
  void Create(const loc::LocalizerInput& in, const TptFrame& frame);
  // Create's steps: the unpaired landmarks in view, nearest first; a
  // feature for one of them, or the reason why not.
  struct CreationCandidate;
  std::vector<CreationCandidate> CreationCandidates(const Pose2& pose, double z_rover, const TptFrame& frame) const;
  bool CreateFeature(const loc::LocalizerInput& in, const TptFrame& frame, const Pose2& pose,
                     const Eigen::Matrix3d& pose_cov, double z_rover, const CreationCandidate& c,
                     std::string* failure);
  void Lose(Feature& f, const std::string& category, const std::string& reason);
  void ForgetOldMemories(double distance_m);

  const TptFactory& factory_;
  const TptOptions& options_;
  int first_frame_;
  TiePointSet tie_points_;
  std::vector<Landmark> landmarks_;
  std::vector<std::unique_ptr<Feature>> features_;
  bool started_ = false;
  std::string disabled_reason_;  // a run that cannot estimate at all says why
  TptRunStats stats_;
  bool has_fix_ = false;
  Pose2 world_from_odom_;
  Eigen::Matrix3d fix_covariance_ = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d input_covariance_at_fix_ = Eigen::Matrix3d::Zero();
  double last_rover_height_ = 0;
};

// The noise-independent part of TPT for one dataset: per-frame images,
// pyramids and disparities, the DTM, the simulated operator's candidates per
// first frame. Thread-safe; shared read-only by the runs of a campaign.
class TptFactory : public loc::LocalizerFactory {
 public:
  // Throws alper::Error on bad options or an unreadable tie-point file. The
  // dataset is copied (its metadata; images are read on demand).
  TptFactory(const Dataset& dataset, const TptOptions& options);

  std::string method() const override { return "tpt"; }
  // A run whose ground segment is options.tie_points_file when set, else the
  // simulated operator with options.operator_sim's noise, drawn from `rng`.
  std::unique_ptr<loc::Localizer> NewRun(int first_frame, Rng& rng) const override;
  // The campaign's entry: the operator noise of the run's noise configuration
  // (NoiseConfig feature_noise_px / orbital_noise_px) instead of the options'.
  std::unique_ptr<loc::Localizer> NewRun(int first_frame, Rng& rng,
                                         const loc::GroundNoise& noise) const override;
  // The same with the operator noise of this run (a campaign's NoiseConfig
  // feature_noise_px / orbital_noise_px); ignored with a tie-point file.
  std::unique_ptr<TptLocalizer> NewTptRun(int first_frame, Rng& rng,
                                          const OperatorNoise& noise) const;
  // A run with given tie-points (a real operator's).
  std::unique_ptr<TptLocalizer> NewRunWithTiePoints(int first_frame, TiePointSet tie_points) const;

  // The ground segment's simulated operator for a run starting at `frame`.
  TiePointSet SimulateTiePoints(int frame, Rng& rng, const OperatorNoise& noise) const;

  const Dataset& dataset() const { return dataset_; }
  const TptOptions& options() const { return options_; }
  const Raster& dtm() const { return dtm_; }
  // Cached per frame (computed on first use, then shared).
  std::shared_ptr<const TptFrame> Frame(int frame) const;
  const OperatorCandidates& Candidates(int frame) const;

 private:
  Dataset dataset_;
  TptOptions options_;
  Raster dtm_;
  bool has_file_ = false;
  TiePointSet file_tie_points_;
  mutable std::mutex mutex_;
  mutable std::vector<std::shared_ptr<const TptFrame>> frames_;
  mutable std::vector<std::unique_ptr<std::mutex>> frame_mutexes_;
  mutable std::map<int, std::shared_ptr<const OperatorCandidates>> candidates_;
};

// The factory of `alper localize --method tpt` and of campaigns.
std::unique_ptr<loc::LocalizerFactory> MakeTptFactory(const Dataset& dataset,
                                                      const TptOptions& options);

// TPT's registry entry ("tpt"; localizers/tpt/method.cpp).
loc::Method TptMethod();

}  // namespace alper::tpt
