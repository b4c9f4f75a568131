#include "alper/campaign/metrics.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace alper::campaign {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

}  // namespace

GroupMetrics ComputeMetrics(const std::vector<const RunRecord*>& runs, double thr) {
  GroupMetrics m;
  m.runs = runs.size();
  std::vector<double> errors, yaw, input, dist, runtime;
  size_t b1 = 0, b2 = 0, b3 = 0, b4 = 0;
  for (const RunRecord* r : runs) {
    runtime.push_back(r->runtime_ms);
    if (!r->estimated) continue;
    ++m.estimates;
    const double e = r->error_xy_m;
    errors.push_back(e);
    if (std::isfinite(r->error_yaw_deg)) yaw.push_back(std::abs(r->error_yaw_deg));
    if (std::isfinite(r->input_error_xy_m)) input.push_back(r->input_error_xy_m);
    if (std::isfinite(r->dr_distance_m)) dist.push_back(r->dr_distance_m);
    if (e <= thr) ++m.successes, ++b1;
    else if (e <= 3) ++b2;
    else if (e <= 10) ++b3;
    else ++b4;
  }
  auto mean = [](const std::vector<double>& v) -> double {
    if (v.empty()) return NAN;
    double s = 0;
    for (double x : v) s += x;
    return s / v.size();
  };
  m.estimation_rate = m.runs ? double(m.estimates) / m.runs : 0;
  m.success_rate = m.estimates ? double(m.successes) / m.estimates : 0;
  m.success_rate_runs = m.runs ? double(m.successes) / m.runs : 0;
  m.mean_error_m = mean(errors);
  if (!errors.empty()) {
    double s2 = 0;
    for (double e : errors) s2 += (e - m.mean_error_m) * (e - m.mean_error_m);
    m.std_error_m = errors.size() > 1 ? std::sqrt(s2 / (errors.size() - 1)) : 0.0;
    m.max_error_m = *std::max_element(errors.begin(), errors.end());
  }
  m.median_error_m = Median(errors);
  m.mean_yaw_error_deg = mean(yaw);
  m.mean_input_error_m = mean(input);
  m.mean_dr_distance_m = mean(dist);
  if (m.estimates) {
    m.share_below_thr = double(b1) / m.estimates;
    m.share_thr_3 = double(b2) / m.estimates;
    m.share_3_10 = double(b3) / m.estimates;
    m.share_above_10 = double(b4) / m.estimates;
  }
  m.wrong_rate_runs = m.runs ? double(b4) / m.runs : 0;
  m.median_runtime_ms = Median(runtime);
  m.mean_runtime_ms = mean(runtime);
  if (m.mean_runtime_ms > 0) m.runs_per_core_second = 1000.0 / m.mean_runtime_ms;
  return m;
}

nlohmann::json GroupMetrics::ToJson() const {
  return {{"runs", runs},
          {"estimates", estimates},
          {"estimation_rate", estimation_rate},
          {"success_rate", success_rate},
          {"success_rate_runs", success_rate_runs},
          {"mean_error_m", Num(mean_error_m)},
          {"std_error_m", Num(std_error_m)},
          {"median_error_m", Num(median_error_m)},
          {"max_error_m", Num(max_error_m)},
          {"mean_yaw_error_deg", Num(mean_yaw_error_deg)},
          {"mean_input_error_m", Num(mean_input_error_m)},
          {"mean_dr_distance_m", Num(mean_dr_distance_m)},
          {"repartition", {{"below_threshold", share_below_thr}, {"threshold_to_3m", share_thr_3},
                           {"3_to_10m", share_3_10}, {"above_10m", share_above_10}}},
          {"wrong_rate_runs", wrong_rate_runs},
          {"median_runtime_ms", Num(median_runtime_ms)},
          {"mean_runtime_ms", Num(mean_runtime_ms)},
          {"runs_per_core_second", Num(runs_per_core_second)}};
}

nlohmann::json Summarize(const std::vector<RunRecord>& runs, double thr) {
  std::map<std::string, std::vector<const RunRecord*>> by_method;
  std::map<std::string, std::map<std::string, std::vector<const RunRecord*>>> by_noise, by_terrain, by_dataset;
  std::map<std::string, nlohmann::json> noise_json;
  // In run-id order: the sums behind means and deviations then do not depend
  // on the order in which threads finished or shards were merged, so a
  // sharded or multi-threaded campaign's summary is bit-identical to a
  // single-threaded one's (it differed in the last digit before).
  std::vector<const RunRecord*> ordered;
  for (const auto& r : runs) ordered.push_back(&r);
  std::sort(ordered.begin(), ordered.end(),
            [](const RunRecord* a, const RunRecord* b) { return a->run_id < b->run_id; });
  for (const RunRecord* run : ordered) {
    const RunRecord& r = *run;
    by_method[r.method].push_back(&r);
    const std::string noise_key = std::to_string(r.noise_id);
    by_noise[r.method][noise_key].push_back(&r);
    by_dataset[r.method][r.dataset].push_back(&r);
    noise_json[noise_key] = r.noise.ToJson();
    // "a=1|b=2": one group per characteristic value.
    size_t start = 0;
    while (start < r.terrain.size()) {
      size_t end = r.terrain.find('|', start);
      if (end == std::string::npos) end = r.terrain.size();
      by_terrain[r.method][r.terrain.substr(start, end - start)].push_back(&r);
      start = end + 1;
    }
  }
  nlohmann::json s;
  s["success_threshold_m"] = thr;
  s["runs"] = runs.size();
  s["methods"] = nlohmann::json::object();
  for (const auto& [method, list] : by_method) {
    nlohmann::json m = ComputeMetrics(list, thr).ToJson();
    m["per_noise"] = nlohmann::json::array();
    for (const auto& [id, group] : by_noise[method]) {
      nlohmann::json g = ComputeMetrics(group, thr).ToJson();
      g["noise_id"] = std::stoi(id);
      g["noise"] = noise_json[id];
      m["per_noise"].push_back(g);
    }
    std::sort(m["per_noise"].begin(), m["per_noise"].end(),
              [](const nlohmann::json& a, const nlohmann::json& b) {
                return a["noise_id"].get<int>() < b["noise_id"].get<int>();
              });
    m["per_terrain"] = nlohmann::json::object();
    for (const auto& [value, group] : by_terrain[method])
      m["per_terrain"][value] = ComputeMetrics(group, thr).ToJson();
    // Datasets that share every terrain characteristic (two fields of one
    // density, one of them seen in panoramas) are told apart only here.
    m["per_dataset"] = nlohmann::json::object();
    for (const auto& [dataset, group] : by_dataset[method])
      m["per_dataset"][dataset] = ComputeMetrics(group, thr).ToJson();
    s["methods"][method] = m;
  }
  return s;
}

}  // namespace alper::campaign
