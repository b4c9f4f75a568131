#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "alper/campaign/runner.h"

namespace alper::campaign {

// Statistics of a group of runs (docs/campaigns.md, "summary.json").
struct GroupMetrics {
  size_t runs = 0, estimates = 0, successes = 0;
  double estimation_rate = 0;     // estimates / runs
  double success_rate = 0;        // successes / estimates (error <= threshold)
  double success_rate_runs = 0;   // successes / runs
  double mean_error_m = NAN, std_error_m = NAN, median_error_m = NAN, max_error_m = NAN;
  double mean_yaw_error_deg = NAN;
  double mean_input_error_m = NAN;
  double mean_dr_distance_m = NAN;
  // Error repartition of the estimates: < thr, thr–3 m, 3–10 m, > 10 m.
  double share_below_thr = 0, share_thr_3 = 0, share_3_10 = 0, share_above_10 = 0;
  double wrong_rate_runs = 0;     // estimates > 10 m off / runs
  double median_runtime_ms = NAN;
  double mean_runtime_ms = NAN;
  // Throughput: a run is single-threaded, so 1000 / mean_runtime_ms (wall
  // time: lower on a loaded machine).
  double runs_per_core_second = NAN;

  nlohmann::json ToJson() const;
};

GroupMetrics ComputeMetrics(const std::vector<const RunRecord*>& runs, double success_threshold_m);

// summary.json: per method, per (method, noise configuration) and per
// (method, terrain characteristic value).
nlohmann::json Summarize(const std::vector<RunRecord>& runs, double success_threshold_m);

}  // namespace alper::campaign
