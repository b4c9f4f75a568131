#include "alper/campaign/regress.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/core/parallel.h"

namespace alper::campaign {
namespace {

struct MetricSpec {
  const char* key;
  bool higher_is_better;
  bool ratio;
  double default_tolerance;  // absolute, or a factor for ratios
};

// Rates are deterministic for a given seed and code, so a tolerance only
// has to absorb deliberate small trade-offs; timings are wall time on a
// shared machine, hence a factor of 2.
constexpr MetricSpec kMetrics[] = {
    {"success_rate", true, false, 0.02},
    {"estimation_rate", true, false, 0.02},
    {"mean_error_m", false, false, 0.05},
    {"wrong_rate_runs", false, false, 0.005},
    {"median_runtime_ms", false, true, 2.0},
};

// Timings below this (ms) are scheduler noise, not a measurement.
constexpr double kMinTimedMs = 1.0;

double Get(const nlohmann::json& m, const char* key) {
  const auto it = m.find(key);
  return it != m.end() && it->is_number() ? it->get<double>() : NAN;
}

}  // namespace

std::vector<RegressRow> CompareWithBaseline(const nlohmann::json& summary,
                                            const nlohmann::json& baseline,
                                            const nlohmann::json& tolerances, double slowdown) {
  if (!(slowdown > 0) || !std::isfinite(slowdown))
    throw Error("CompareWithBaseline: slowdown must be a finite number > 0, got " + std::to_string(slowdown));
  std::vector<RegressRow> rows;
  const auto& now = summary.at("methods");
  const auto& base = baseline.at("methods");
  for (const auto& [method, b] : base.items()) {
    for (const auto& spec : kMetrics) {
      RegressRow r;
      r.method = method;
      r.metric = spec.key;
      r.higher_is_better = spec.higher_is_better;
      r.ratio = spec.ratio;
      r.tolerance = JsonGetOr<double>(tolerances, spec.key, "tolerances", spec.default_tolerance);
      r.baseline = Get(b, spec.key);
      if (!now.contains(method)) {
        r.current = NAN;
        r.status = "WORSE";
        rows.push_back(r);
        continue;
      }
      r.current = Get(now[method], spec.key);
      if (std::isnan(r.baseline) && std::isnan(r.current)) {
        r.status = "ok";
      } else if (std::isnan(r.current) || std::isnan(r.baseline)) {
        // An error metric that vanished means no estimates any more.
        r.status = std::isnan(r.current) ? "WORSE" : "new";
      } else if (r.ratio && r.baseline < kMinTimedMs) {
        r.status = "ok";  // too short to time on a shared machine
      } else if (r.ratio) {
        const double factor = r.baseline > 0 ? r.current / r.baseline / slowdown : 1.0;
        r.status = factor > r.tolerance ? "WORSE" : factor < 1.0 / r.tolerance ? "better" : "ok";
      } else {
        const double gain = (r.current - r.baseline) * (r.higher_is_better ? 1 : -1);
        r.status = gain < -r.tolerance - 1e-12 ? "WORSE" : gain > 1e-12 ? "better" : "ok";
      }
      rows.push_back(r);
    }
  }
  for (const auto& [method, m] : now.items()) {
    if (base.contains(method)) continue;
    RegressRow r;
    r.method = method;
    r.metric = "success_rate";
    r.current = Get(m, "success_rate");
    r.baseline = NAN;
    r.status = "new";
    rows.push_back(r);
  }
  return rows;
}

double CalibrationMs(int threads) {
  threads = std::max(1, threads);
  // Sorting and square roots over 2^18 pseudo-random doubles: branches,
  // memory and floating point, like the localisers; about 30 ms.
  auto work = [](uint64_t seed) {
    std::vector<double> v(1 << 18);
    uint64_t x = seed;
    for (double& d : v) {
      x = x * 6364136223846793005ULL + 1442695040888963407ULL;
      d = static_cast<double>(x >> 11) * 0x1.0p-53;
    }
    std::sort(v.begin(), v.end());
    double s = 0;
    for (double d : v) s += std::sqrt(d);
    return s;
  };
  std::vector<double> ms;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<double> sink(threads);
    ParallelFor(threads, threads, [&](size_t t) { sink[t] = work(1000 + t); });
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

std::string FormatRegressTable(const std::vector<RegressRow>& rows) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%-8s %-18s %12s %12s %12s %10s  %s\n", "method", "metric",
                "baseline", "now", "change", "tolerance", "status");
  out += line;
  for (const auto& r : rows) {
    char change[32] = "-";
    if (std::isfinite(r.baseline) && std::isfinite(r.current)) {
      if (r.ratio && r.baseline > 0) std::snprintf(change, sizeof change, "x%.2f", r.current / r.baseline);
      else std::snprintf(change, sizeof change, "%+.4f", r.current - r.baseline);
    }
    char tol[32];
    std::snprintf(tol, sizeof tol, r.ratio ? "x%.2f" : "%.4f", r.tolerance);
    std::snprintf(line, sizeof line, "%-8s %-18s %12.4f %12.4f %12s %10s  %s\n", r.method.c_str(),
                  r.metric.c_str(), r.baseline, r.current, change, tol, r.status.c_str());
    out += line;
  }
  return out;
}

bool AnyWorse(const std::vector<RegressRow>& rows) {
  for (const auto& r : rows)
    if (r.status == "WORSE") return true;
  return false;
}

}  // namespace alper::campaign
