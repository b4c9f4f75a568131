#include "campaign/noise.h"

#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/json_io.h"

namespace alper::campaign {

std::string NoiseConfig::Label() const {
  char buf[160];
  std::snprintf(buf, sizeof buf, "off=%gm hdg=%gdeg step=%gm/%gdeg feat=%gpx", initial_offset_m,
                initial_heading_deg, step_error_m, step_heading_deg, feature_noise_px);
  return buf;
}

nlohmann::json NoiseConfig::ToJson() const {
  return {{"initial_offset_m", initial_offset_m}, {"initial_heading_deg", initial_heading_deg},
          {"step_error_m", step_error_m},         {"step_heading_deg", step_heading_deg},
          {"feature_noise_px", feature_noise_px}, {"orbital_noise_px", orbital_noise_px}};
}

NoiseConfig NoiseConfig::FromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw Error(where + ": a noise configuration must be an object");
  static const char* kKeys[] = {"initial_offset_m", "initial_heading_deg", "step_error_m",
                                "step_heading_deg", "feature_noise_px",   "orbital_noise_px"};
  for (const auto& [key, value] : j.items()) {
    bool known = false;
    for (const char* k : kKeys) known |= key == k;
    if (!known)
      throw Error(where + ": unknown key '" + key +
                  "' (allowed: initial_offset_m, initial_heading_deg, step_error_m, "
                  "step_heading_deg, feature_noise_px, orbital_noise_px)");
  }
  NoiseConfig n;
  double* fields[] = {&n.initial_offset_m, &n.initial_heading_deg, &n.step_error_m,
                      &n.step_heading_deg, &n.feature_noise_px,   &n.orbital_noise_px};
  for (int i = 0; i < 6; ++i) {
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
  double distance = 0;
  for (int f = first; f <= last; ++f) {
    const Pose2 truth = gt[f].world_from_rover.ToPose2();
    if (f > first) {
      const Pose2 prev_truth = gt[f - 1].world_from_rover.ToPose2();
      distance += (truth.translation() - prev_truth.translation()).norm();
      // The increment in the rover frame (true, or as the odometry measured it).
      const Pose2 step = steps_from[f - 1].world_from_rover.ToPose2().Inverse() *
                         steps_from[f].world_from_rover.ToPose2();
      Pose2 noisy_step(step.x + sigma_step_axis * rng.Normal(),
                       step.y + sigma_step_axis * rng.Normal(),
                       step.yaw + sigma_step_yaw * rng.Normal());
      input = input * noisy_step;
      var_xy += noise.step_error_m * noise.step_error_m / 2;
      var_yaw += sigma_step_yaw * sigma_step_yaw;
    }
    loc::LocalizerInput in;
    in.frame = f;
    in.t = gt[f].t;
    in.world_from_rover = input;
    double odo_xy = 0, odo_yaw = 0;
    if (odometry) {
      const double drift = DegToRad(belief.heading_drift_deg_per_m);
      const double sys_xy = belief.scale_error_pct / 100 * distance + 0.5 * drift * distance * distance;
      const double sys_yaw = drift * distance;
      odo_xy = sys_xy * sys_xy + std::pow(belief.position_noise_m_per_sqrt_m, 2) * distance;
      odo_yaw = sys_yaw * sys_yaw + std::pow(DegToRad(belief.heading_noise_deg_per_sqrt_m), 2) * distance;
    }
    in.covariance = Eigen::Vector3d(var_xy + odo_xy, var_xy + odo_xy, var_yaw + odo_yaw).asDiagonal();
    in.distance_m = distance;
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
