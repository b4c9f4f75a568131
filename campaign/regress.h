#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace alper::campaign {

// One compared metric of `alper regress`.
struct RegressRow {
  std::string method, metric;
  double baseline = 0, current = 0, tolerance = 0;
  bool higher_is_better = true;
  bool ratio = false;   // compared as current / baseline (timings)
  std::string status;   // "ok", "better", "WORSE", "new"
};

// Compares the summary.json of a campaign with a baseline (the same layout,
// written by --update). A metric is WORSE when it moved the wrong way by
// more than its tolerance (absolute for rates and errors, a factor for
// timings); a method missing from the baseline is "new", one missing from
// the current summary is WORSE.
// `slowdown` is how much slower the machine is now than when the baseline
// was taken (CalibrationMs now / then): timing ratios are divided by it.
std::vector<RegressRow> CompareWithBaseline(const nlohmann::json& summary,
                                            const nlohmann::json& baseline,
                                            const nlohmann::json& tolerances, double slowdown = 1.0);

// Wall time (ms, median of 5) of a fixed workload run at once on `threads`
// threads (the campaign's): the speed of the machine as the campaign sees
// it, other load included. Timings of a loaded machine compare with a
// baseline once divided by the ratio of two calibrations.
double CalibrationMs(int threads);

// The table printed by `alper regress`.
std::string FormatRegressTable(const std::vector<RegressRow>& rows);
bool AnyWorse(const std::vector<RegressRow>& rows);

}  // namespace alper::campaign
