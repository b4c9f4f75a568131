#include "alper/testing/dicor/monte_carlo.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "alper/core/error.h"
#include "alper/core/stats.h"

namespace alper::dicor {

RunOutcome RunToFirstEstimate(const DicorFactory& factory,
                              const std::vector<loc::LocalizerInput>& inputs,
                              const std::vector<Pose2>& truth) {
  if (factory.options().reject_uncertain)
    throw Error("RunToFirstEstimate: the factory must have reject_uncertain = false");
  if (inputs.size() != truth.size()) throw Error("RunToFirstEstimate: inputs and truth differ");
  RunOutcome out;
  if (inputs.empty()) return out;
  auto run = factory.NewDicorRun(inputs.front().frame);
  for (size_t i = 0; i < inputs.size(); ++i) {
    const loc::LocalizerEstimate e = run->Process(inputs[i]);
    if (!e.estimated) {
      out.reason = e.reason;
      continue;
    }
    const Eigen::Vector2d err = e.world_from_rover.translation() - truth[i].translation();
    ++out.attempts;
    if (!out.raw_estimated) {
      out.raw_estimated = true;
      out.raw_error_m = err.norm();
    }
    if (e.degraded) {
      out.reason = e.reason;
      out.rejections.push_back(e.reason);
      continue;
    }
    out.estimated = true;
    out.error_m = err.norm();
    out.error_xy = err;
    out.frame = inputs[i].frame;
    out.distance_m = inputs[i].distance_m;
    out.covariance = e.covariance.topLeftCorner<2, 2>();
    out.sigma_m = run->last_report().match.analysis.max_sigma_m;
    out.reason.clear();
    break;
  }
  return out;
}

void MonteCarloStats::Add(const RunOutcome& r) {
  ++runs;
  if (r.raw_estimated) {
    raw_errors.push_back(r.raw_error_m);
    raw_success += r.raw_error_m <= success_m;
    raw_above_3m += r.raw_error_m > 3.0;
  }
  if (r.estimated) {
    errors.push_back(r.error_m);
    success += r.error_m <= success_m;
    above_3m += r.error_m > 3.0;
  }
}

double MonteCarloStats::RawSuccessRate() const {
  return raw_errors.empty() ? 0.0 : double(raw_success) / raw_errors.size();
}
double MonteCarloStats::RawMedian() const { return Quantile(raw_errors, 0.5); }
double MonteCarloStats::EstimationRate() const { return runs ? double(errors.size()) / runs : 0.0; }
double MonteCarloStats::SuccessRate() const {
  return errors.empty() ? 0.0 : double(success) / errors.size();
}
double MonteCarloStats::Median() const { return Quantile(errors, 0.5); }
double MonteCarloStats::WrongRate() const { return runs ? double(above_3m) / runs : 0.0; }

std::string MonteCarloStats::Summary() const {
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "%d runs | no rejection: estimated %zu, success %.1f %%, median %.3f m, >3 m %d | "
                "with rejection: estimation rate %.1f %%, success %.1f %%, median %.3f m, "
                ">3 m %.2f %% of runs",
                runs, raw_errors.size(), 100 * RawSuccessRate(), RawMedian(), raw_above_3m,
                100 * EstimationRate(), 100 * SuccessRate(), Median(), 100 * WrongRate());
  return buf;
}

std::vector<FramePose> ToFramePoses(const std::vector<Pose2>& trajectory, double dt_s) {
  std::vector<FramePose> out;
  out.reserve(trajectory.size());
  for (size_t i = 0; i < trajectory.size(); ++i) {
    FramePose f;
    f.frame = static_cast<int>(i);
    f.t = i * dt_s;
    f.world_from_rover = Pose3(QuaternionFromRpy(0, 0, trajectory[i].yaw),
                               Eigen::Vector3d(trajectory[i].x, trajectory[i].y, 0.0));
    out.push_back(f);
  }
  return out;
}

}  // namespace alper::dicor
