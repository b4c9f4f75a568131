// `alper bench dicor`: one DICOR estimate on a standard synthetic input with a
// time breakdown per step and the exhaustive cv::matchTemplate peer beside
// it; `--monte-carlo N` measures success rates the way a campaign does, on
// the synthetic study scene or on a dataset (docs/dicor.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/apps/commands.h"
#include "alper/campaign/noise.h"
#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/localizers/dicor/dicor.h"
#include "alper/localizers/dicor/dicor_options_io.h"
#include "alper/testing/dicor/monte_carlo.h"
#include "alper/testing/dicor/synthetic.h"

namespace alper::apps {
namespace {

namespace synth = dicor::synth;

struct BenchDicorArgs {
  int repeat = 10;
  double window_m = 20.0;
  double heading_deg = 0;  // timed estimates: the input path turned by this about its start
  double heading_std_deg = -1;  // its std (< 0: heading_deg); the search covers yaw_search_sigmas of it
  std::vector<double> sun_deg{45.0};
  bool peer = true;
  double site_m = 84.0;
  uint64_t seed = 1;
  std::string config;  // DICOR options JSON
  // Monte-Carlo
  int monte_carlo = 0;
  std::vector<double> offsets_m{20.0};
  std::vector<double> steps_m{0.3};
  double albedo_contrast = synth::TerrainOptions().albedo_contrast;
  double rock_spacing_m = synth::TerrainOptions().rock_spacing_m;
  bool river = false;
  std::string dataset;
  std::string out_csv;
};

dicor::DicorOptions LoadOptions(const std::string& path) {
  if (path.empty()) return dicor::DicorOptions();
  return dicor::DicorOptionsFromJson(LoadJsonFile(path), path);
}

void RunTiming(const BenchDicorArgs& a) {
  dicor::DicorOptions o = LoadOptions(a.config);
  // The search window is exactly +-window_m: sigma = window_m, no margin.
  o.window_sigmas = 1.0;
  o.window_margin_m = 0.0;
  o.max_window_m = std::max(o.max_window_m, a.window_m);
  o.reject_uncertain = false;
  o.confirmations = 0;  // the same acquisition is estimated `repeat` times
  const double sun = a.sun_deg.front();

  // Standard input: a synthetic site (sun 45 deg for the orbiter), a 13 m
  // straight drive ending near its centre at 0.3 m steps, an input error of
  // (4.3, -6.2) m: mosaic and window stay inside an 84 m map.
  const auto t_scene = Clock::now();
  synth::TerrainOptions to;
  to.size_m = a.site_m;
  to.seed = a.seed;
  const synth::Terrain terrain = synth::MakeTerrain(to);
  const synth::OrbitalImage orbital =
      synth::MakeOrbital(terrain, synth::Render(terrain, {45, 135}), synth::OrbitalOptions());
  const cv::Mat1f radiance = synth::Render(terrain, {sun, 135});
  const synth::LocalOrthoMaker maker(terrain, radiance, synth::RoverCameraOptions());
  std::vector<Pose2> truth;
  for (int i = 0; i < 45; ++i) truth.emplace_back(-12.0 + 0.3 * i * std::cos(0.2), -1.5 + 0.3 * i * std::sin(0.2), 0.2);
  const double scene_s = Since(t_scene);
  const auto t_ortho = Clock::now();
  std::vector<dicor::LocalOrtho> frames;
  for (size_t i = 0; i < truth.size(); ++i) frames.push_back(maker.Make(truth[i], 1000 + i));
  const double ortho_s = Since(t_ortho) / frames.size();

  const auto t_factory = Clock::now();
  const dicor::DicorFactory factory(orbital.image, orbital.georef, orbital.noise_sigma_dn, frames, o);
  const double factory_s = Since(t_factory);
  const auto t_pre = Clock::now();
  for (int i = 0; i < a.repeat; ++i)
    dicor::PrepareFrame(0, frames.back(), o.preprocess, o.local_noise_dn);
  const double preprocess_s = Since(t_pre) / std::max(a.repeat, 1);

  // Fill the buffer with a small window (cheap), then time `repeat`
  // estimates of the last acquisition with the full window.
  const Eigen::Vector2d offset(4.3, -6.2);
  auto run = factory.NewDicorRun(0);
  double distance = 0;
  loc::LocalizerInput in;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (i > 0) distance += (truth[i].translation() - truth[i - 1].translation()).norm();
    in.frame = static_cast<int>(i);
    // Dead reckoning from a start offset and heading_deg off.
    const Pose2 drift = Pose2(offset.x(), offset.y(), 0) * truth[0] * Pose2(0, 0, DegToRad(a.heading_deg)) *
                        truth[0].Inverse();
    in.world_from_rover = drift * truth[i];
    in.covariance = Eigen::Vector3d(0.01, 0.01, 1e-4).asDiagonal();
    in.distance_m = distance;
    if (i + 1 < truth.size()) run->Process(in);
  }
  const double sigma_yaw = std::max(DegToRad(a.heading_std_deg >= 0 ? a.heading_std_deg : a.heading_deg), 0.01);
  in.covariance = Eigen::Vector3d(a.window_m * a.window_m, a.window_m * a.window_m, sigma_yaw * sigma_yaw).asDiagonal();
  double mosaic_s = 0, coarse_s = 0, refine_s = 0, analysis_s = 0;
  loc::LocalizerEstimate e;
  const auto t_est = Clock::now();
  for (int i = 0; i < a.repeat; ++i) {
    e = run->Process(in);
    const dicor::DicorReport& r = run->last_report();
    mosaic_s += r.mosaic_s;
    coarse_s += r.match.coarse_s;
    refine_s += r.match.refine_s;
    analysis_s += r.match.analysis_s;
  }
  const int n = std::max(a.repeat, 1);
  const double estimate_s = Since(t_est) / n;
  const dicor::DicorReport& r = run->last_report();
  const double error = e.estimated ? (e.world_from_rover.translation() - truth.back().translation()).norm() : NAN;

  std::printf("alper bench dicor: synthetic %.0f m site, rover sun %.0f deg (orbital 45), window +-%.1f m, "
              "%d repeat(s)\n", a.site_m, sun, a.window_m, a.repeat);
  std::printf("  input: %d layers, %d mosaic px, %d fine / %d coarse samples, %d coarse + %d fine "
              "shifts scored\n", r.mosaic_layers, r.mosaic_valid_px, r.match.fine_samples,
              r.match.coarse_samples, r.match.coarse_shifts, r.match.fine_shifts);
  std::printf("  %s\n", r.BriefReport().c_str());
  const int half = static_cast<int>(std::floor(
      std::min(o.yaw_search_sigmas * RadToDeg(sigma_yaw), o.max_yaw_search_deg) / o.yaw_step_deg));
  std::printf("  heading window +-%.1f deg: %d turn(s) %.1f deg apart\n", half * o.yaw_step_deg, 2 * half + 1,
              o.yaw_step_deg);
  std::printf("  error %.3f m, heading %.2f deg over %d turn(s) (%s)\n", error,
              e.estimated ? RadToDeg(WrapAngle(e.world_from_rover.yaw - truth.back().yaw)) : NAN, r.yaw_trials,
              e.estimated ? (e.degraded ? "flagged" : "accepted") : e.reason.c_str());
  std::printf("  scene build (not part of DICOR)        %9.1f ms\n", 1e3 * scene_s);
  std::printf("  orthorectification, synthetic stand-in %9.3f ms / frame\n", 1e3 * ortho_s);
  std::printf("  factory: orbital + %zu frames prepared  %9.1f ms (once per dataset)\n", frames.size(), 1e3 * factory_s);
  std::printf("  pre-processing of one frame            %9.3f ms (cached per frame)\n", 1e3 * preprocess_s);
  std::printf("  per estimate:\n");
  std::printf("    mosaic                               %9.3f ms\n", 1e3 * mosaic_s / n);
  std::printf("    coarse search                        %9.3f ms\n", 1e3 * coarse_s / n);
  std::printf("    full-resolution refinement           %9.3f ms\n", 1e3 * refine_s / n);
  std::printf("    score-map analysis                   %9.3f ms\n", 1e3 * analysis_s / n);
  std::printf("    total (Process)                      %9.3f ms\n", 1e3 * estimate_s);

  if (!a.peer) return;
  // The peer: exhaustive full-resolution cv::matchTemplate (TM_CCOEFF_NORMED,
  // masked) of the same mosaic over the same window of the same
  // pre-processed orbital image, at each turn DICOR screens (the mosaic
  // turned about the rover by cv::warpAffine, bilinear), the best turn
  // winning.
  const dicor::Mosaic& m = run->last_mosaic();
  const cv::Mat1f& orb = factory.orbital().fine().image;
  const int pad = static_cast<int>(std::ceil(0.5 * std::hypot(m.image.cols, m.image.rows))) -
                  std::min(m.image.cols, m.image.rows) / 2 + 1;
  cv::Mat1f img;
  cv::Mat1b valid;
  cv::copyMakeBorder(m.image, img, pad, pad, pad, pad, cv::BORDER_CONSTANT, 0);
  cv::copyMakeBorder(m.valid, valid, pad, pad, pad, pad, cv::BORDER_CONSTANT, 0);
  const int col0 = m.col0 - pad, row0 = m.row0 - pad;
  const int wc = static_cast<int>(std::ceil(a.window_m / 0.25)), wr = wc;
  const int c0 = std::max(0, col0 - wc), r0 = std::max(0, row0 - wr);
  const int c1 = std::min(orb.cols, col0 + img.cols + wc);
  const int r1 = std::min(orb.rows, row0 + img.rows + wr);
  if (c1 - c0 < img.cols || r1 - r0 < img.rows) {
    std::printf("  peer: window leaves the map\n");
    return;
  }
  const cv::Mat1f region = orb(cv::Rect(c0, r0, c1 - c0, r1 - r0));
  // The rover's pixel in the padded mosaic: the turns are about it.
  const Eigen::Vector2d rover_px =
      factory.orbital().georef().WorldToPixel(in.world_from_rover.x, in.world_from_rover.y) -
      Eigen::Vector2d(col0, row0);
  double best = -2, best_turn = 0;
  Eigen::Vector2d best_shift = Eigen::Vector2d::Zero();
  int shifts = 0;
  const auto t_peer = Clock::now();
  for (int k = -half; k <= half; ++k) {
    // Relative to the mosaic DICOR kept (turned by its heading offset).
    const double turn_deg = k * o.yaw_step_deg - r.mosaic_turn_deg;
    cv::Mat1f ti = img;  // shares img's pixels: warpAffine gives it new ones
    cv::Mat1b tv = valid;
    if (turn_deg != 0) {
      ti = cv::Mat1f();
      tv = cv::Mat1b();
      // Positive angles turn the image counter-clockwise as displayed
      // (north up): counter-clockwise in the world.
      const cv::Mat rot = cv::getRotationMatrix2D(cv::Point2f(rover_px.x(), rover_px.y()), turn_deg, 1.0);
      cv::warpAffine(img, ti, rot, img.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
      cv::warpAffine(valid, tv, rot, valid.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    }
    cv::Mat1f result;
    cv::matchTemplate(region, ti, result, cv::TM_CCOEFF_NORMED, tv);
    cv::patchNaNs(result, -2.0);
    double v = 0;
    cv::Point loc;
    cv::minMaxLoc(result, nullptr, &v, nullptr, &loc);
    shifts += result.cols * result.rows;
    if (v > best) {
      best = v;
      best_turn = k * o.yaw_step_deg;
      best_shift = {(c0 + loc.x - col0) * 0.25, -(r0 + loc.y - row0) * 0.25};
    }
  }
  const double peer_s = Since(t_peer);
  const double peer_error = (in.world_from_rover.translation() + best_shift - truth.back().translation()).norm();
  std::printf("  peer cv::matchTemplate TM_CCOEFF_NORMED (masked, %d turn(s), %d shifts): error %.3f m, "
              "heading %.2f deg, score %.3f, %.1f ms (%.1fx DICOR's total)\n", 2 * half + 1, shifts, peer_error,
              RadToDeg(WrapAngle(in.world_from_rover.yaw + DegToRad(best_turn) - truth.back().yaw)), best,
              1e3 * peer_s, peer_s / estimate_s);
}

// Monte-Carlo runs of one factory over the noise configurations, the way
// the campaign engine does them (random 15-40 m sub-segments, the noisy
// input of campaign::MakeNoisyTrajectory, stop at the first estimate).
void MeasureConfigs(const BenchDicorArgs& a, const dicor::DicorFactory& factory,
                    const std::vector<FramePose>& gt, const std::string& label, CsvWriter* csv) {
  for (double off : a.offsets_m)
    for (double step : a.steps_m) {
      campaign::NoiseConfig noise;
      noise.initial_offset_m = off;
      noise.step_error_m = step;
      dicor::MonteCarloStats stats;
      std::vector<double> nees;
      const auto t = Clock::now();
      for (int i = 0; i < a.monte_carlo; ++i) {
        Rng rng = Rng::ForStream(a.seed, i);
        const auto [first, last] = campaign::PickSubSegment(gt, 15, 40, rng);
        const auto traj = campaign::MakeNoisyTrajectory(gt, first, last, noise, rng);
        const dicor::RunOutcome r = dicor::RunToFirstEstimate(factory, traj.inputs, traj.truth);
        stats.Add(r);
        const double n2 = r.estimated ? r.error_xy.dot(r.covariance.inverse() * r.error_xy) : NAN;
        if (r.estimated) nees.push_back(n2);
        if (csv)
          csv->WriteRow({label, CsvWriter::Format(off), CsvWriter::Format(step), std::to_string(i),
                         std::to_string(r.raw_estimated), CsvWriter::Format(r.raw_error_m),
                         std::to_string(r.estimated), CsvWriter::Format(r.error_m),
                         CsvWriter::Format(r.sigma_m), CsvWriter::Format(n2),
                         std::to_string(r.attempts),
                         CsvWriter::Format(r.distance_m), r.reason});
      }
      double nees_median = NAN;
      if (!nees.empty()) {
        std::nth_element(nees.begin(), nees.begin() + nees.size() / 2, nees.end());
        nees_median = nees[nees.size() / 2];
      }
      std::printf("%s, offset %4.1f m, step %.2f m: %s | NEES median %.2f (chi2_2: 1.39) | "
                  "%.1f ms/run\n", label.c_str(), off, step, stats.Summary().c_str(), nees_median,
                  1e3 * Since(t) / std::max(a.monte_carlo, 1));
      std::fflush(stdout);
    }
}

void RunMonteCarlo(const BenchDicorArgs& a) {
  dicor::DicorOptions o = LoadOptions(a.config);
  o.reject_uncertain = false;  // both policies from one pass (monte_carlo.h)
  std::unique_ptr<CsvWriter> csv;
  if (!a.out_csv.empty())
    csv = std::make_unique<CsvWriter>(
        a.out_csv, std::vector<std::string>{"input", "offset_m", "step_error_m", "run",
                                            "raw_estimated", "raw_error_m", "estimated", "error_m",
                                            "sigma_m", "nees", "attempts", "distance_m", "reason"});
  const auto t0 = Clock::now();
  if (!a.dataset.empty()) {
    const Dataset d = Dataset::Open(a.dataset);
    const auto factory = dicor::MakeDicorFactory(d, o);
    std::printf("alper bench dicor --monte-carlo %d --dataset %s: %d frames, factory in %.1f s\n",
                a.monte_carlo, a.dataset.c_str(), d.frame_count(), Since(t0));
    MeasureConfigs(a, *factory, d.poses(), d.name(), csv.get());
    return;
  }
  synth::TerrainOptions to;
  to.seed = a.seed;
  to.albedo_contrast = a.albedo_contrast;
  to.rock_spacing_m = a.rock_spacing_m;
  to.river_bed = a.river;
  const synth::StudyScene scene = synth::MakeStudyScene(to, synth::OrbitalOptions(), {45, 135});
  const std::vector<FramePose> gt = dicor::ToFramePoses(scene.trajectory);
  std::printf("alper bench dicor --monte-carlo %d: synthetic study scene (%.0f m, %zu frames, "
              "albedo contrast %.2f, rocks every %.1f m%s), built in %.1f s\n", a.monte_carlo,
              to.size_m, gt.size(), to.albedo_contrast, to.rock_spacing_m,
              to.river_bed ? ", river bed" : "", Since(t0));
  for (double sun : a.sun_deg) {
    const auto frames = synth::MakeLocalOrthos(scene, {sun, 135}, synth::RoverCameraOptions(), 1000);
    const dicor::DicorFactory factory(scene.orbital.image, scene.orbital.georef,
                                      scene.orbital.noise_sigma_dn, frames, o);
    char label[64];
    std::snprintf(label, sizeof label, "sun %2.0f deg", sun);
    MeasureConfigs(a, factory, gt, label, csv.get());
  }
}

}  // namespace

void AddDicorBenchCommand(CLI::App& app) {
  auto a = std::make_shared<BenchDicorArgs>();
  CLI::App* cmd = BenchSubcommand(app, "dicor", "DICOR: one estimate with a time breakdown and the "
                                                "matchTemplate peer; or a Monte-Carlo measurement");
  cmd->add_option("--repeat", a->repeat, "estimates timed (instruction counts by difference)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--window-m", a->window_m, "half-size of the search window, m")->check(CLI::PositiveNumber);
  cmd->add_option("--heading-deg", a->heading_deg,
                  "timed estimates: the input heading this far off, deg")
      ->check(CLI::Range(0.0, 45.0));
  cmd->add_option("--heading-std-deg", a->heading_std_deg,
                  "timed estimates: the input heading's std, deg (default: --heading-deg); the search "
                  "covers yaw_search_sigmas of it")
      ->check(CLI::Range(0.0, 45.0));
  cmd->add_option("--sun-elevation", a->sun_deg, "rover sun elevation(s), deg (orbital: 45)")
      ->delimiter(',');
  cmd->add_flag("!--no-peer", a->peer, "skip the cv::matchTemplate peer");
  cmd->add_option("--site-m", a->site_m, "side of the timing site, m")->check(CLI::Range(48.0, 200.0));
  cmd->add_option("--seed", a->seed, "scene seed");
  cmd->add_option("--config", a->config, "DICOR options (JSON, docs/dicor.md)");
  cmd->add_option("--monte-carlo", a->monte_carlo, "runs per configuration (0: timing benchmark)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--offset-m", a->offsets_m, "initial offsets, m (Monte-Carlo)")->delimiter(',');
  cmd->add_option("--step-error-m", a->steps_m, "step errors, m RMS (Monte-Carlo)")->delimiter(',');
  cmd->add_option("--albedo-contrast", a->albedo_contrast, "study scene: relative soil albedo std");
  cmd->add_option("--rock-spacing-m", a->rock_spacing_m, "study scene: mean rock-to-rock distance, m");
  cmd->add_flag("--river", a->river, "study scene: a meandering channel across the site");
  cmd->add_option("--dataset", a->dataset, "Monte-Carlo on a dataset instead of the study scene");
  cmd->add_option("--out", a->out_csv, "Monte-Carlo: per-run CSV");
  cmd->callback([a] {
    if (a->sun_deg.empty()) throw Error("--sun-elevation: give at least one value");
    if (a->monte_carlo > 0)
      RunMonteCarlo(*a);
    else
      RunTiming(*a);
  });
}

}  // namespace alper::apps
