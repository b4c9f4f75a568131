#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "alper/campaign/noise.h"
#include "alper/core/dataset.h"

namespace alper::campaign {

// One frame of a localisation run along a whole dataset (`alper localize`).
struct FrameResult {
  int frame = 0;
  double t = 0, distance_m = 0;
  Pose2 truth, input;             // ground truth and noisy input (dead reckoning)
  loc::LocalizerEstimate estimate;
  Pose2 navigation;               // last fix propagated with odometry since (input before any fix)
  double error_xy_m = NAN, error_yaw_deg = NAN;  // of the estimate, when there is one
  double input_error_xy_m = 0, navigation_error_xy_m = 0;
};

struct LocalizeSummary {
  std::string method;
  int frames = 0, estimates = 0, successes = 0;
  double mean_error_m = NAN, max_error_m = NAN, mean_yaw_error_deg = NAN;
  double success_rate = 0;               // successes / estimates
  double final_input_error_m = NAN;      // dead reckoning at the end
  double final_navigation_error_m = NAN; // fixes + odometry at the end
  double distance_m = 0;
  double runtime_ms = 0;                 // all frames (cache building excluded)
  std::string last_reason;               // when there was no estimate at all
};

// Runs `method` over every frame of `dataset` with input poses drawn from
// `noise` (stream `seed`): the same roll for every method given the same
// seed. With `use_odometry` the increments come from the dataset's
// odometry.csv (its drift model), otherwise from the ground truth.
std::vector<FrameResult> LocalizeAlong(const Dataset& dataset, const std::string& method,
                                       const nlohmann::json& options, const NoiseConfig& noise,
                                       uint64_t seed, double success_threshold_m,
                                       LocalizeSummary* summary, bool use_odometry = true);

// Writes the per-frame CSV of a run.
void WriteFrameResults(const std::string& path, const std::vector<FrameResult>& results);

}  // namespace alper::campaign
