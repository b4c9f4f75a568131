#include "alper/campaign/noise.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::campaign {

std::string NoiseConfig::Label() const {
  char buf[224];
  int n = std::snprintf(buf, sizeof buf, "off=%gm hdg=%gdeg step=%gm/%gdeg feat=%gpx", initial_offset_m,
                        initial_heading_deg, step_error_m, step_heading_deg, feature_noise_px);
  if (scale_error_pct > 0 || heading_drift_deg_per_m > 0)
    std::snprintf(buf + n, sizeof buf - n, " scale=%g%% drift=%gdeg/m", scale_error_pct, heading_drift_deg_per_m);
  return buf;
}

namespace {

// The configuration keys, in the order of NoiseConfig's fields.
constexpr const char* kKeys[] = {"initial_offset_m", "initial_heading_deg", "step_error_m",
                                 "step_heading_deg", "scale_error_pct",     "heading_drift_deg_per_m",
                                 "feature_noise_px", "orbital_noise_px"};
constexpr int kNumKeys = sizeof kKeys / sizeof kKeys[0];

std::array<double*, kNumKeys> Fields(NoiseConfig& n) {
  return {&n.initial_offset_m, &n.initial_heading_deg, &n.step_error_m,     &n.step_heading_deg,
          &n.scale_error_pct,  &n.heading_drift_deg_per_m, &n.feature_noise_px, &n.orbital_noise_px};
}

}  // namespace

nlohmann::json NoiseConfig::ToJson() const {
  nlohmann::json j = {{"initial_offset_m", initial_offset_m}, {"initial_heading_deg", initial_heading_deg},
                      {"step_error_m", step_error_m},         {"step_heading_deg", step_heading_deg},
                      {"feature_noise_px", feature_noise_px}, {"orbital_noise_px", orbital_noise_px}};
  // The drift keys came later: a configuration without them reads as before
  // (the config.json of a campaign to resume compares equal).
  if (scale_error_pct > 0) j["scale_error_pct"] = scale_error_pct;
  if (heading_drift_deg_per_m > 0) j["heading_drift_deg_per_m"] = heading_drift_deg_per_m;
  return j;
}

NoiseConfig NoiseConfig::FromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw Error(where + ": a noise configuration must be an object");
  for (const auto& [key, value] : j.items()) {
    if (std::find_if(std::begin(kKeys), std::end(kKeys), [&](const char* k) { return key == k; }) ==
        std::end(kKeys)) {
      std::string allowed;
      for (const char* k : kKeys) allowed += (allowed.empty() ? "" : ", ") + std::string(k);
      throw Error(where + ": unknown key '" + key + "' (allowed: " + allowed + ")");
    }
  }
  NoiseConfig n;
  const auto fields = Fields(n);
  for (int i = 0; i < kNumKeys; ++i) {
    *fields[i] = JsonGetOr<double>(j, kKeys[i], where, 0.0);
    if (!(*fields[i] >= 0) || !std::isfinite(*fields[i]))
      throw Error(where + ": key '" + kKeys[i] + "' must be a finite number >= 0");
  }
  return n;
}

OdometryBelief OdometryBeliefOf(const Dataset& dataset) {
  OdometryBelief b;
  const nlohmann::json& m = dataset.manifest();
  const std::string src = dataset.Path("manifest.json");
  b.scale_error_pct = JsonGetOr<double>(m, "scene.odometry.scale_error_pct", src, 0.0);
  b.heading_drift_deg_per_m = JsonGetOr<double>(m, "scene.odometry.heading_drift_deg_per_m", src, 0.0);
  b.position_noise_m_per_sqrt_m = JsonGetOr<double>(m, "scene.odometry.position_noise_m_per_sqrt_m", src, 0.0);
  b.heading_noise_deg_per_sqrt_m = JsonGetOr<double>(m, "scene.odometry.heading_noise_deg_per_sqrt_m", src, 0.0);
  return b;
}

Eigen::Vector2d OdometryVariance(const OdometryBelief& belief, double d) {
  const double drift = DegToRad(belief.heading_drift_deg_per_m);
  const double sys_xy = belief.scale_error_pct / 100 * d + 0.5 * drift * d * d;
  const double sys_yaw = drift * d;
  return {sys_xy * sys_xy + std::pow(belief.position_noise_m_per_sqrt_m, 2) * d,
          sys_yaw * sys_yaw + std::pow(DegToRad(belief.heading_noise_deg_per_sqrt_m), 2) * d};
}

NoisyTrajectory MakeNoisyTrajectory(const std::vector<FramePose>& gt, int first, int last,
                                    const NoiseConfig& noise, Rng& rng,
                                    const std::vector<FramePose>* odometry, const OdometryBelief& belief) {
  if (odometry && odometry->size() != gt.size())
    throw Error("MakeNoisyTrajectory: odometry has " + std::to_string(odometry->size()) +
                " frames, ground truth " + std::to_string(gt.size()));
  const std::vector<FramePose>& steps_from = odometry ? *odometry : gt;
  if (first < 0 || last >= static_cast<int>(gt.size()) || first > last)
    throw Error("MakeNoisyTrajectory: frames " + std::to_string(first) + ".." +
                std::to_string(last) + " outside 0.." + std::to_string(gt.size() - 1));
  NoisyTrajectory out;
  // Draw the whole roll first, in a fixed order, so that the stream of a run
  // does not depend on what the localiser does with it.
  const double direction = rng.Uniform(0, 2 * M_PI);
  const double heading_sign = rng.Uniform() < 0.5 ? -1.0 : 1.0;
  // The drift's signs are drawn only when it is configured, so that the
  // streams of configurations without it are those they always were.
  const double scale_sign = noise.scale_error_pct > 0 ? (rng.Uniform() < 0.5 ? -1.0 : 1.0) : 0.0;
  const double drift_sign = noise.heading_drift_deg_per_m > 0 ? (rng.Uniform() < 0.5 ? -1.0 : 1.0) : 0.0;
  const double scale = 1 + scale_sign * noise.scale_error_pct / 100;
  const double drift_per_m = drift_sign * DegToRad(noise.heading_drift_deg_per_m);
  OdometryBelief drift_belief;
  drift_belief.scale_error_pct = noise.scale_error_pct;
  drift_belief.heading_drift_deg_per_m = noise.heading_drift_deg_per_m;
  const double sigma_step_axis = noise.step_error_m / std::sqrt(2.0);
  const double sigma_step_yaw = DegToRad(noise.step_heading_deg);

  Pose2 input = gt[first].world_from_rover.ToPose2();
  input.x += noise.initial_offset_m * std::cos(direction);
  input.y += noise.initial_offset_m * std::sin(direction);
  input.yaw = WrapAngle(input.yaw + heading_sign * DegToRad(noise.initial_heading_deg));
  // The rover's belief of its uncertainty: the initial error level as σ, then
  // the step errors' variance accumulated.
  double var_xy = std::pow(std::max(noise.initial_offset_m, 0.05), 2);
  double var_yaw = std::pow(std::max(DegToRad(noise.initial_heading_deg), DegToRad(0.5)), 2);
  const double var_xy0 = var_xy, var_yaw0 = var_yaw;
  double distance = 0;
  for (int f = first; f <= last; ++f) {
    const Pose2 truth = gt[f].world_from_rover.ToPose2();
    if (f > first) {
      const Pose2 prev_truth = gt[f - 1].world_from_rover.ToPose2();
      distance += (truth.translation() - prev_truth.translation()).norm();
      // The increment in the rover frame (true, or as the odometry measured it).
      const Pose2 step = steps_from[f - 1].world_from_rover.ToPose2().Inverse() *
                         steps_from[f].world_from_rover.ToPose2();
      const double length = std::hypot(step.x, step.y);
      Pose2 noisy_step(scale * step.x + sigma_step_axis * rng.Normal(),
                       scale * step.y + sigma_step_axis * rng.Normal(),
                       step.yaw + drift_per_m * length + sigma_step_yaw * rng.Normal());
      input = input * noisy_step;
      var_xy += noise.step_error_m * noise.step_error_m / 2;
      var_yaw += sigma_step_yaw * sigma_step_yaw;
    }
    loc::LocalizerInput in;
    in.frame = f;
    in.t = gt[f].t;
    in.world_from_rover = input;
    Eigen::Vector2d odo = OdometryVariance(drift_belief, distance);
    if (odometry) odo += OdometryVariance(belief, distance);
    in.covariance = Eigen::Vector3d(var_xy + odo.x(), var_xy + odo.x(), var_yaw + odo.y()).asDiagonal();
    in.distance_m = distance;
    in.odometry.known = true;
    in.odometry.random_var_xy = var_xy - var_xy0;
    in.odometry.random_var_yaw = var_yaw - var_yaw0;
    in.odometry.scale_sigma = noise.scale_error_pct / 100;
    in.odometry.heading_rate_sigma = DegToRad(noise.heading_drift_deg_per_m);
    if (odometry) {
      in.odometry.random_var_xy += std::pow(belief.position_noise_m_per_sqrt_m, 2) * distance;
      in.odometry.random_var_yaw += std::pow(DegToRad(belief.heading_noise_deg_per_sqrt_m), 2) * distance;
      in.odometry.scale_sigma = std::hypot(in.odometry.scale_sigma, belief.scale_error_pct / 100);
      in.odometry.heading_rate_sigma =
          std::hypot(in.odometry.heading_rate_sigma, DegToRad(belief.heading_drift_deg_per_m));
    }
    out.inputs.push_back(in);
    out.truth.push_back(truth);
  }
  return out;
}

std::pair<int, int> PickSubSegment(const std::vector<FramePose>& gt, double min_length_m,
                                   double max_length_m, Rng& rng) {
  if (gt.empty()) throw Error("PickSubSegment: empty trajectory");
  std::vector<double> along(gt.size(), 0.0);
  for (size_t i = 1; i < gt.size(); ++i)
    along[i] = along[i - 1] + (gt[i].world_from_rover.translation.head<2>() -
                               gt[i - 1].world_from_rover.translation.head<2>()).norm();
  const double total = along.back();
  const double length = std::min(rng.Uniform(min_length_m, max_length_m), total);
  const double start = rng.Uniform(0, total - length);
  int first = 0;
  while (first + 1 < static_cast<int>(gt.size()) && along[first + 1] <= start) ++first;
  int last = first;
  while (last + 1 < static_cast<int>(gt.size()) && along[last] - along[first] < length) ++last;
  return {first, last};
}

}  // namespace alper::campaign
