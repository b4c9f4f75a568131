#include "alper/testing/cm/harness.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "alper/core/error.h"
#include "alper/core/progress.h"

namespace alper::cm::harness {

std::string Metrics::Summary() const {
  char b[512];
  std::snprintf(b, sizeof b,
                "runs %d  success %.1f %%  estimated %.1f %%  wrong(>10 m) %.2f %%  mean error %.3f m  "
                "mean heading error %.2f deg  max error %.2f m  mean distance %.1f m",
                runs, 100 * success_rate(), 100 * estimation_rate(), 100 * wrong_rate(), mean_error_m,
                mean_heading_error_deg, max_error_m, mean_distance_m);
  std::string s = b;
  if (!reasons.empty()) {
    s += "\n  no estimate:";
    for (const auto& [k, v] : reasons) s += " [" + k + ": " + std::to_string(v) + "]";
  }
  return s;
}

SceneData PrepareScene(const synthetic::SceneOptions& so, const synthetic::DemOptions& dem,
                       const RockExtractionOptions& extraction, bool progress) {
  SceneData d;
  d.scene = synthetic::MakeScene(so);
  auto fc = std::make_shared<FrameCandidates>(d.scene.poses.size());
  Rng rng = Rng::ForStream(so.seed, 0xde77);
  Progress p("synthetic DEMs + rock extraction", d.scene.poses.size(), progress);
  for (size_t f = 0; f < d.scene.poses.size(); ++f) {
    const Raster r = synthetic::RenderDem(d.scene, d.scene.poses[f], dem, rng);
    (*fc)[f] = ExtractRocks(r, extraction);
    p.Tick();
  }
  p.Finish();
  d.candidates = fc;
  const double half = 0.5 * so.size_m;
  const int px = static_cast<int>(std::lround(so.size_m / 0.25));
  d.ortho = Georef{-half, half, 0.25, px, px};
  return d;
}

std::vector<RunResult> RunMonteCarlo(const SceneData& d, const CmOptions& options, const NoiseLevel& nz,
                                     const HarnessOptions& h) {
  options.Check();
  const auto& poses = d.scene.poses;
  const int n = static_cast<int>(poses.size());
  if (n < 2) throw Error("harness::RunMonteCarlo: the scene has fewer than 2 frames");
  const double step = d.scene.distance_m[1] - d.scene.distance_m[0];
  const int nmax = static_cast<int>(std::ceil(h.max_distance_m / step));
  std::vector<RunResult> out;
  Progress progress("cm monte-carlo", h.runs, h.progress);
  const double sxy_step = nz.relative_error_m / std::sqrt(2.0);
  const double syaw_step =
      DegToRad(nz.relative_heading_deg >= 0 ? nz.relative_heading_deg : 2.0 * nz.relative_error_m);
  for (int r = 0; r < h.runs; ++r) {
    Rng rng = Rng::ForStream(h.seed, static_cast<uint64_t>(r));
    RunResult res;
    const int start = n > nmax + 1 ? static_cast<int>(rng.UniformInt(n - nmax)) : 0;
    res.start_frame = start;
    auto orbital = std::make_shared<OrbitalNetwork>(
        SimulateOperatorPicks(d.scene.catalogue, d.ortho, options.operator_picks, rng));
    CmLocalizer loc(d.candidates, orbital, options);
    const Pose2 t0 = poses[start].ToPose2();
    const double ang = rng.Uniform(0, 2 * M_PI);
    const double herr = DegToRad(nz.initial_heading_deg) * (rng.Uniform() < 0.5 ? -1 : 1);
    Pose2 noisy(t0.x + nz.initial_offset_m * std::cos(ang), t0.y + nz.initial_offset_m * std::sin(ang),
                WrapAngle(t0.yaw + herr));
    const double sxy = std::max(0.5, nz.covariance_scale * nz.initial_offset_m);
    const double syaw = std::max(DegToRad(1.0), nz.covariance_scale * DegToRad(nz.initial_heading_deg));
    Eigen::Matrix3d cov = Eigen::Vector3d(sxy * sxy, sxy * sxy, syaw * syaw).asDiagonal();
    for (int k = start; k < n; ++k) {
      if (k > start) {
        const Pose2 inc = poses[k - 1].ToPose2().Inverse() * poses[k].ToPose2();
        const Pose2 ninc(inc.x + rng.Normal() * sxy_step, inc.y + rng.Normal() * sxy_step,
                         inc.yaw + rng.Normal() * syaw_step);
        // Covariance propagation of noisy = noisy * ninc.
        Eigen::Matrix3d j = Eigen::Matrix3d::Identity();
        const Eigen::Vector2d rd = noisy.rotation() * ninc.translation();
        j(0, 2) = -rd.y();
        j(1, 2) = rd.x();
        Eigen::Matrix3d q = Eigen::Vector3d(sxy_step * sxy_step, sxy_step * sxy_step, syaw_step * syaw_step).asDiagonal();
        Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
        rot.topLeftCorner<2, 2>() = noisy.rotation();
        cov = j * cov * j.transpose() + rot * q * rot.transpose();
        noisy = noisy * ninc;
      }
      loc::LocalizerInput in;
      in.frame = k;
      in.t = k;
      in.world_from_rover = noisy;
      in.covariance = cov;
      in.distance_m = d.scene.distance_m[k] - d.scene.distance_m[start];
      if (!res.estimated) res.distance_m = in.distance_m;
      const loc::LocalizerEstimate e = loc.Process(in);
      if (loc.last_report().attempted || res.reason.empty()) res.reason = e.reason;
      if (h.log_attempts && loc.last_report().attempted) {
        const auto& m = loc.last_report().matching;
        const Pose2 t = poses[k].ToPose2();
        Attempt a;
        a.distance_m = in.distance_m;
        a.num_local = m.num_local;
        a.score = m.best_score;
        a.second_score = m.second_score;
        a.extra = m.best_extra;
        a.hypotheses = m.hypotheses;
        a.second_distance_m = m.second_distance_m;
        a.world_from_odom = m.best_world_from_odom;
        a.odom_from_rover = in.world_from_rover;
        a.estimated = e.estimated;
        const Pose2 p = e.estimated ? e.world_from_rover : m.best_world_from_rover;
        if (e.estimated || m.hypotheses > 0) {
          a.error_m = std::hypot(p.x - t.x, p.y - t.y);
          a.heading_error_deg = std::abs(RadToDeg(WrapAngle(p.yaw - t.yaw)));
        }
        res.attempts.push_back(a);
      }
      if (e.estimated && !res.estimated) {
        const Pose2 t = poses[k].ToPose2();
        res.estimated = true;
        res.error_m = std::hypot(e.world_from_rover.x - t.x, e.world_from_rover.y - t.y);
        res.heading_error_deg = std::abs(RadToDeg(WrapAngle(e.world_from_rover.yaw - t.yaw)));
        res.inliers = e.inliers;
        res.reason.clear();
        if (h.stop_at_first) break;
      }
      if (in.distance_m >= h.max_distance_m) break;
    }
    out.push_back(res);
    progress.Tick();
  }
  progress.Finish();
  return out;
}

Metrics Replay(const std::vector<RunResult>& runs, const Policy& p) {
  std::vector<RunResult> replayed;
  for (const auto& r : runs) {
    RunResult x;
    x.reason = "no attempt passes the policy";
    for (const auto& a : r.attempts)
      if (a.error_m >= 0 && a.score >= p.min_score + p.per_log_hypothesis * std::log1p(a.hypotheses) &&
          a.extra >= p.min_extra &&
          (a.score - a.second_score >= p.margin || a.second_distance_m <= p.margin_beyond_m)) {
        x.estimated = true;
        x.error_m = a.error_m;
        x.heading_error_deg = a.heading_error_deg;
        x.distance_m = a.distance_m;
        break;
      }
    replayed.push_back(x);
  }
  return Summarize(replayed);
}

Metrics Summarize(const std::vector<RunResult>& runs) {
  Metrics m;
  m.runs = static_cast<int>(runs.size());
  double se = 0, sh = 0, sd = 0;
  for (const auto& r : runs) {
    if (r.estimated) {
      ++m.estimated;
      se += r.error_m;
      sh += r.heading_error_deg;
      sd += r.distance_m;
      m.max_error_m = std::max(m.max_error_m, r.error_m);
      if (r.error_m <= 1.25) ++m.success;
      if (r.error_m > 10.0) ++m.wrong;
    } else {
      const std::string key = r.reason.substr(0, r.reason.find(':'));
      ++m.reasons[key.empty() ? "none" : key];
    }
  }
  if (m.estimated) {
    m.mean_error_m = se / m.estimated;
    m.mean_heading_error_deg = sh / m.estimated;
    m.mean_distance_m = sd / m.estimated;
  }
  return m;
}

}  // namespace alper::cm::harness
