// `alper bench cm`: the CM cycle benchmark (paper Table 2) on a built-in
// synthetic input, and a Monte-Carlo mode on synthetic scenes.
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "alper/apps/commands.h"
#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/testing/cm/harness.h"
#include "alper/localizers/cm/cm_localizer.h"
#include "alper/localizers/cm/cm_options_io.h"
#include "alper/testing/cm/synthetic_scene.h"

namespace alper::apps {
namespace {

struct BenchCmArgs {
  int repeat = 10;
  uint64_t seed = 1;
  std::string config;         // CM options JSON
  int monte_carlo = 0;        // runs; 0 = timing benchmark
  double density_m = 4.0;     // mean nearest-neighbour rock distance of the synthetic scene
  double offset_m = 20.0, heading_deg = 20.0, relative_m = 0.05;
  double distance_m = 40.0;
  double path_m = 80.0;
  int scenes = 1;
  bool paper_like = false;
};

cm::CmOptions LoadOptions(const std::string& path) {
  if (path.empty()) return cm::CmOptions();
  return cm::CmOptionsFromJson(LoadJsonFile(path), path);
}

void RunTiming(const BenchCmArgs& a) {
  const cm::CmOptions options = LoadOptions(a.config);
  // The standard input: a fixed synthetic scene (the paper-like 4 m rock
  // field: one 0.2-1 m rock per 16 m^2), its DEMs rendered before timing;
  // the network is filled along 18 m of traverse (untimed), then `repeat`
  // cycles are timed on the next 24 DEMs in turn, each forced to estimate the
  // pose with a 10 m / 10 deg input error (sigma 5 m / 5 deg).
  cm::synthetic::SceneOptions so;
  so.seed = a.seed;
  so.trajectory.length_m = 30;
  so.rocks.paper_like = true;
  const cm::synthetic::Scene scene = cm::synthetic::MakeScene(so);
  cm::synthetic::DemOptions dopt;
  Rng rng(a.seed);
  const int warm = 60, cycle_frames = 24;
  std::vector<Raster> dems;
  for (int f = 0; f < warm + cycle_frames; ++f) dems.push_back(cm::synthetic::RenderDem(scene, scene.poses[f], dopt, rng));
  Rng op_rng(a.seed + 1);
  const Georef ortho{-0.5 * so.size_m, 0.5 * so.size_m, 0.25, static_cast<int>(so.size_m / 0.25),
                     static_cast<int>(so.size_m / 0.25)};
  auto orbital = std::make_shared<cm::OrbitalNetwork>(
      cm::SimulateOperatorPicks(scene.catalogue, ortho, options.operator_picks, op_rng));
  cm::CmOptions o = options;
  o.extraction.sensor_in_level = {dopt.mast_x_m, 0};
  cm::CmLocalizer loc(nullptr, orbital, o);
  // Exact increments in an odometry frame 10 m and 10 deg off.
  const Pose2 odom_from_world(10.0 * std::cos(0.7), 10.0 * std::sin(0.7), DegToRad(10.0));
  auto input = [&](int f) {
    loc::LocalizerInput in;
    in.frame = f;
    in.world_from_rover = odom_from_world * scene.poses[f].ToPose2();
    in.covariance = Eigen::Vector3d(25, 25, std::pow(DegToRad(5.0), 2)).asDiagonal();
    in.distance_m = scene.distance_m[f];
    return in;
  };
  for (int f = 0; f < warm; ++f) loc.ProcessDem(input(f), dems[f]);
  double grid = 0, plane = 0, blob = 0, extraction = 0, network = 0, estimation = 0, total = 0;
  int estimates = 0, landmarks = 0, hypotheses = 0, triangles = 0, cached = 0, enumerated = 0;
  std::map<std::string, int> reasons;  // of the cycles without estimate
  for (int i = 0; i < a.repeat; ++i) {
    const int f = warm + i % cycle_frames;
    loc.ForceNextAttempt();
    const auto t0 = Clock::now();
    const loc::LocalizerEstimate e = loc.ProcessDem(input(f), dems[f]);
    total += std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    const cm::CmCycleReport& r = loc.last_report();
    grid += r.extraction.grid_ms;
    plane += r.extraction.plane_ms;
    blob += r.extraction.blob_ms;
    extraction += r.extraction_ms;
    network += r.network_ms;
    estimation += r.estimation_ms;
    estimates += e.estimated;
    if (!e.estimated) reasons[e.reason]++;
    landmarks += r.network.confirmed;
    hypotheses += r.matching.hypotheses;
    triangles += r.matching.triangles_tried;
    cached += r.matching.cached_queries;
    enumerated += r.matching.enumerated_queries;
  }
  const double n = std::max(1, a.repeat);
  std::printf("alper bench cm: %d cycles on the built-in synthetic input (seed %llu), %.1f confirmed landmarks, "
              "%.0f local triangles and %.0f hypotheses per estimation, %d/%d estimates\n",
              a.repeat, static_cast<unsigned long long>(a.seed), landmarks / n, triangles / n, hypotheses / n, estimates,
              a.repeat);
  for (const auto& [why, count] : reasons) std::printf("  no estimate (%d cycles): %s\n", count, why.c_str());
  // The cycles are a run's steady state: each asks the triangles of the
  // previous attempts again (docs/cm.md, Speed).
  std::printf("  triplet queries answered from the index's cache: %d of %d\n", cached, cached + enumerated);
  std::printf("%-22s %12s %7s\n", "function", "mean (ms)", "%");
  auto row = [&](const char* name, double v) { std::printf("%-22s %12.3f %7.1f\n", name, v / n, total > 0 ? 100 * v / total : 0.0); };
  row("Rock extraction", extraction);
  row("  Grid creation", grid);
  row("  Plane fitting", plane);
  row("  Blob detection", blob);
  row("Network update", network);
  row("Pose estimation", estimation);
  row("Full cycle", total);
}

void RunMonteCarlo(const BenchCmArgs& a) {
  const cm::CmOptions options = LoadOptions(a.config);
  cm::harness::NoiseLevel nz;
  nz.initial_offset_m = a.offset_m;
  nz.initial_heading_deg = a.heading_deg;
  nz.relative_error_m = a.relative_m;
  cm::harness::HarnessOptions h;
  h.runs = a.monte_carlo;
  h.max_distance_m = a.distance_m;
  std::vector<cm::harness::RunResult> all;
  for (int s = 0; s < a.scenes; ++s) {
    cm::synthetic::SceneOptions so;
    so.seed = a.seed + s;
    so.rocks.mean_rock_distance_m = a.density_m;
    so.rocks.paper_like = a.paper_like;
    so.trajectory.length_m = a.path_m;
    so.size_m = std::max(100.0, a.path_m + 40);
    cm::synthetic::DemOptions dopt;
    cm::CmOptions o = options;
    o.extraction.sensor_in_level = {dopt.mast_x_m, 0};
    const auto data = cm::harness::PrepareScene(so, dopt, o.extraction, true);
    h.seed = a.seed * 1000003 + s;
    h.progress = true;
    const auto runs = cm::harness::RunMonteCarlo(data, o, nz, h);
    const auto m = cm::harness::Summarize(runs);
    std::printf("scene %llu (%zu catalogued rocks, %zu frames): %s\n", static_cast<unsigned long long>(so.seed),
                data.scene.catalogue.size(), data.scene.poses.size(), m.Summary().c_str());
    all.insert(all.end(), runs.begin(), runs.end());
  }
  std::printf("all: %s density %.1f m, offset %.1f m, heading %.1f deg, relative %.3f m/acquisition: %s\n", a.paper_like ? "paper-like" : "generator-law", a.density_m,
              a.offset_m, a.heading_deg, a.relative_m, cm::harness::Summarize(all).Summary().c_str());
}

}  // namespace

void AddCmBenchCommand(CLI::App& app) {
  auto args = std::make_shared<BenchCmArgs>();
  CLI::App* cmd = BenchSubcommand(app, "cm", "CM cycle timings (paper Table 2) on a built-in synthetic input");
  cmd->add_option("--repeat", args->repeat, "number of timed cycles")->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", args->seed, "seed of the synthetic input");
  cmd->add_option("--config", args->config, "CM options (JSON, see docs/cm.md)");
  cmd->add_option("--monte-carlo", args->monte_carlo, "instead: this many Monte-Carlo runs per synthetic scene");
  cmd->add_option("--density", args->density_m, "Monte-Carlo: mean nearest-neighbour rock distance (m)");
  cmd->add_option("--offset", args->offset_m, "Monte-Carlo: initial position error (m)");
  cmd->add_option("--heading", args->heading_deg, "Monte-Carlo: initial heading error (deg)");
  cmd->add_option("--relative", args->relative_m, "Monte-Carlo: relative error per acquisition (m)");
  cmd->add_option("--distance", args->distance_m, "Monte-Carlo: longest run without estimate (m)");
  cmd->add_option("--path", args->path_m, "Monte-Carlo: trajectory length of each scene (m)");
  cmd->add_option("--scenes", args->scenes, "Monte-Carlo: number of scenes (seeds seed, seed+1, ...)");
  cmd->add_flag("--paper-like", args->paper_like,
                "Monte-Carlo: one rock per density^2 m^2, sizes uniform in 0.2-1 m (instead of the generator's law)");
  cmd->callback([args]() {
    if (args->monte_carlo > 0)
      RunMonteCarlo(*args);
    else
      RunTiming(*args);
  });
}

}  // namespace alper::apps
