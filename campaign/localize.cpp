#include "alper/campaign/localize.h"

#include <chrono>
#include <cmath>

#include "alper/localizers/registry.h"
#include "alper/core/csv.h"

namespace alper::campaign {

std::vector<FrameResult> LocalizeAlong(const Dataset& dataset, const std::string& method,
                                       const nlohmann::json& options, const NoiseConfig& noise,
                                       uint64_t seed, double thr, LocalizeSummary* summary,
                                       bool use_odometry) {
  const auto factory = loc::MakeFactory(method, dataset, options);
  Rng roll_rng = Rng::ForStream(seed, 0);
  Rng method_rng = Rng::ForStream(seed, 1);
  const NoisyTrajectory traj =
      MakeNoisyTrajectory(dataset.poses(), 0, dataset.frame_count() - 1, noise, roll_rng,
                          use_odometry ? &dataset.odometry() : nullptr, OdometryBeliefOf(dataset));
  const auto start = std::chrono::steady_clock::now();
  auto localizer = factory->NewRun(0, method_rng, {noise.feature_noise_px, noise.orbital_noise_px});
  std::vector<FrameResult> out;
  LocalizeSummary s;
  s.method = method;
  bool have_fix = false;
  Pose2 fix_pose, input_at_fix;
  double sum_err = 0, sum_yaw = 0;
  int yaw_count = 0;
  for (size_t i = 0; i < traj.inputs.size(); ++i) {
    FrameResult r;
    const auto& in = traj.inputs[i];
    r.frame = in.frame;
    r.t = in.t;
    r.distance_m = in.distance_m;
    r.truth = traj.truth[i];
    r.input = in.world_from_rover;
    r.estimate = localizer->Process(in);
    r.input_error_xy_m = std::hypot(r.input.x - r.truth.x, r.input.y - r.truth.y);
    if (r.estimate.estimated) {
      const Pose2& e = r.estimate.world_from_rover;
      r.error_xy_m = std::hypot(e.x - r.truth.x, e.y - r.truth.y);
      ++s.estimates;
      s.successes += r.error_xy_m <= thr;
      sum_err += r.error_xy_m;
      s.max_error_m = std::isnan(s.max_error_m) ? r.error_xy_m : std::max(s.max_error_m, r.error_xy_m);
      // A position-only fix keeps the dead-reckoned heading.
      fix_pose = r.estimate.has_yaw ? e : Pose2(e.x, e.y, r.input.yaw);
      if (r.estimate.has_yaw) {
        r.error_yaw_deg = RadToDeg(WrapAngle(e.yaw - r.truth.yaw));
        sum_yaw += std::abs(r.error_yaw_deg);
        ++yaw_count;
      }
      input_at_fix = r.input;
      have_fix = true;
    } else {
      s.last_reason = r.estimate.reason;
    }
    // Navigation: the last fix moved by the odometry increment since it.
    r.navigation = have_fix ? fix_pose * (input_at_fix.Inverse() * r.input) : r.input;
    r.navigation_error_xy_m = std::hypot(r.navigation.x - r.truth.x, r.navigation.y - r.truth.y);
    out.push_back(r);
  }
  s.runtime_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  s.frames = static_cast<int>(out.size());
  if (s.estimates) {
    s.mean_error_m = sum_err / s.estimates;
    s.success_rate = double(s.successes) / s.estimates;
  }
  if (yaw_count) s.mean_yaw_error_deg = sum_yaw / yaw_count;
  if (!out.empty()) {
    s.final_input_error_m = out.back().input_error_xy_m;
    s.final_navigation_error_m = out.back().navigation_error_xy_m;
    s.distance_m = out.back().distance_m;
  }
  if (summary) *summary = s;
  return out;
}

void WriteFrameResults(const std::string& path, const std::vector<FrameResult>& results) {
  CsvWriter w(path, {"frame", "t", "distance_m", "gt_x", "gt_y", "gt_yaw_deg", "input_x", "input_y",
                     "input_yaw_deg", "estimated", "degraded", "x", "y", "yaw_deg", "has_yaw",
                     "error_xy_m", "error_yaw_deg", "input_error_xy_m", "nav_x", "nav_y",
                     "navigation_error_xy_m", "sigma_x_m", "sigma_y_m", "inliers", "score", "reason"});
  auto f = [](double v) { return CsvWriter::Format(v); };
  for (const auto& r : results) {
    const auto& e = r.estimate;
    w.WriteRow({std::to_string(r.frame), f(r.t), f(r.distance_m), f(r.truth.x), f(r.truth.y),
                f(RadToDeg(r.truth.yaw)), f(r.input.x), f(r.input.y), f(RadToDeg(r.input.yaw)),
                e.estimated ? "1" : "0", e.degraded ? "1" : "0",
                e.estimated ? f(e.world_from_rover.x) : "nan", e.estimated ? f(e.world_from_rover.y) : "nan",
                e.estimated && e.has_yaw ? f(RadToDeg(e.world_from_rover.yaw)) : "nan",
                e.has_yaw ? "1" : "0", f(r.error_xy_m), f(r.error_yaw_deg), f(r.input_error_xy_m),
                f(r.navigation.x), f(r.navigation.y), f(r.navigation_error_xy_m),
                e.estimated ? f(std::sqrt(e.covariance(0, 0))) : "nan",
                e.estimated ? f(std::sqrt(e.covariance(1, 1))) : "nan", std::to_string(e.inliers),
                f(e.score), e.reason});
  }
}

}  // namespace alper::campaign
