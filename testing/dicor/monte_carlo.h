#pragma once

// Monte-Carlo helpers shared by the DICOR tests and `alper bench dicor`: one
// run fed to a DicorFactory the way the campaign engine does it (frames in
// order, stop at the first estimate), scored under both policies at once.
// The noisy inputs come from the caller (campaign::MakeNoisyTrajectory), so
// that this file stays below the campaign layer.

#include <string>
#include <vector>

#include "alper/core/dataset.h"
#include "alper/localizers/dicor/dicor.h"

namespace alper::dicor {

struct RunOutcome {
  // First estimate whatever the score-map analysis says ("no rejection").
  bool raw_estimated = false;
  double raw_error_m = 0;
  // First estimate the analysis accepts ("with rejection"): later frames are
  // tried after a rejection, as a run goes on.
  bool estimated = false;
  double error_m = 0;
  int frame = -1;
  int attempts = 0;           // estimates computed (rejected ones included)
  double distance_m = 0;      // driven before the accepted estimate
  double sigma_m = 0;         // largest std of its covariance
  Eigen::Vector2d error_xy = Eigen::Vector2d::Zero();  // estimate - truth
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  std::string reason;         // last reason for no / a rejected estimate
  std::vector<std::string> rejections;  // reasons of the rejected attempts
};

// `factory` must have reject_uncertain = false (rejections are read from the
// `degraded` flag, so that both policies come out of one pass). `truth[i]`
// is the true pose of `inputs[i]`.
RunOutcome RunToFirstEstimate(const DicorFactory& factory,
                              const std::vector<loc::LocalizerInput>& inputs,
                              const std::vector<Pose2>& truth);

struct MonteCarloStats {
  int runs = 0;
  std::vector<double> raw_errors, errors;  // m, of the runs with an estimate
  int raw_success = 0, raw_above_3m = 0;   // no rejection
  int success = 0, above_3m = 0;           // with rejection
  double success_m = 1.25;                 // the paper's success threshold (5 HiRISE px)

  void Add(const RunOutcome& r);
  double RawSuccessRate() const;   // successes / estimates, no rejection
  double RawMedian() const;
  double EstimationRate() const;   // with rejection: estimates / runs
  double SuccessRate() const;      // with rejection: successes / estimates
  double Median() const;
  double WrongRate() const;        // with rejection: estimates > 3 m / runs
  std::string Summary() const;
};

// Ground-truth poses of a planar trajectory (z = 0, level), one per `dt_s`.
std::vector<FramePose> ToFramePoses(const std::vector<Pose2>& trajectory, double dt_s = 1.0);

}  // namespace alper::dicor
