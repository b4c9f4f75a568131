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
std::vector<RegressRow> CompareWithBaseline(const nlohmann::json& summary,
                                            const nlohmann::json& baseline,
                                            const nlohmann::json& tolerances);

// The table printed by `alper regress`.
std::string FormatRegressTable(const std::vector<RegressRow>& rows);
bool AnyWorse(const std::vector<RegressRow>& rows);

}  // namespace alper::campaign
