#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "alper/localizers/cm/cm_localizer.h"
#include "alper/testing/cm/synthetic_scene.h"

namespace alper::cm::harness {

// A Monte-Carlo harness on synthetic scenes, for CM's tests and `alper bench
// cm --monte-carlo`: noise rolls on the input poses, random sub-segments, a
// run stops at its first estimate (as in the paper, 4.2.2). Campaigns on
// datasets go through the campaign engine (campaign/).

struct NoiseLevel {
  double initial_offset_m = 0;       // initial position error: this magnitude, uniform direction (m)
  double initial_heading_deg = 0;    // initial heading error: this magnitude, random sign (deg)
  double relative_error_m = 0;       // per acquisition: r.m.s. 2D error of the odometry increment (m)
  double relative_heading_deg = -1;  // per acquisition: sigma of the heading increment error (deg);
                                     // < 0: 2 deg per metre of relative_error_m
  // Input covariance given to the localiser: sigma = covariance_scale * the
  // initial error (at least 0.5 m, 1 deg), growing with the relative noise
  // (campaign/noise.cpp uses 1: sigma = the initial error).
  double covariance_scale = 1.0;
};

struct HarnessOptions {
  int runs = 100;
  double max_distance_m = 40.0;  // a run without an estimate stops after this distance (m)
  uint64_t seed = 1;
  bool progress = false;
  bool log_attempts = false;     // record every attempt of a run
  bool stop_at_first = true;     // a run stops at its first estimate (paper 4.2.2)
};

// One pose-estimation attempt of a run (HarnessOptions::log_attempts).
struct Attempt {
  double distance_m = 0;
  int num_local = 0;
  double score = 0, second_score = 0;
  int extra = 0;
  int hypotheses = 0;               // scored by the attempt
  double second_distance_m = 0;     // between the best and the second hypotheses
  Pose2 world_from_odom;            // the best hypothesis
  Pose2 odom_from_rover;            // the input pose
  bool estimated = false;           // accepted by the options in use
  double error_m = -1;              // of the estimate, or of the best hypothesis (-1: none)
  double heading_error_deg = 0;
};

struct RunResult {
  bool estimated = false;
  double error_m = 0, heading_error_deg = 0;  // of the first estimate
  double distance_m = 0;                      // driven until it (or until the run stopped)
  int inliers = 0;
  std::string reason;                         // of the last attempt when no estimate
  int start_frame = 0;
  std::vector<Attempt> attempts;              // with HarnessOptions::log_attempts
};

struct Metrics {
  int runs = 0, estimated = 0, success = 0, wrong = 0;
  double mean_error_m = 0, mean_heading_error_deg = 0, mean_distance_m = 0;
  double max_error_m = 0;
  std::map<std::string, int> reasons;         // no-estimate reasons (text before ':')
  double success_rate() const { return runs ? double(success) / runs : 0; }       // error <= 1.25 m, of all runs
  double estimation_rate() const { return runs ? double(estimated) / runs : 0; }
  double wrong_rate() const { return runs ? double(wrong) / runs : 0; }           // error > 10 m, of all runs
  std::string Summary() const;
};

struct SceneData {
  synthetic::Scene scene;
  std::shared_ptr<const FrameCandidates> candidates;
  Georef ortho;  // the orbital image extent (the whole site, 0.25 m/px)
};

// Builds the scene, renders every frame's DEM and extracts its rocks (the
// noise-independent, cached part).
SceneData PrepareScene(const synthetic::SceneOptions& scene, const synthetic::DemOptions& dem,
                       const RockExtractionOptions& extraction, bool progress = false);

std::vector<RunResult> RunMonteCarlo(const SceneData& data, const CmOptions& options, const NoiseLevel& noise,
                                     const HarnessOptions& harness);
Metrics Summarize(const std::vector<RunResult>& runs);

// An acceptance policy replayed on logged attempts (runs made with
// log_attempts, permissive matching options and stop_at_first false): the
// first attempt of each run with score >= min_score + per_log_hypothesis ln(1
// + hypotheses), extra >= min_extra and score - second >= margin is its
// estimate.
struct Policy {
  double min_score = 0;
  int min_extra = 0;
  double margin = 0;
  double per_log_hypothesis = 0;  // min_score grows by this times ln(1 + hypotheses)
  double margin_beyond_m = 0;     // the margin applies to a second hypothesis farther than this
};
Metrics Replay(const std::vector<RunResult>& runs, const Policy& policy);

}  // namespace alper::cm::harness
