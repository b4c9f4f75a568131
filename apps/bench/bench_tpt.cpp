// `alper bench tpt`: the TPT board segment's cost on a rendered dataset (by
// default the test scene, datasets/tpt_small): one tracking step of 5 targets
// (pyramid, ZNCC search, landmark measurement), one pose estimate (2D rigid
// fit), and whole acquisitions of a run. `--only` and `--repeat` isolate one
// part, so that instruction counts can be taken by difference with
// valgrind --tool=callgrind (docs/tpt.md).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "alper/apps/commands.h"
#include "alper/core/error.h"
#include "alper/localizers/common/rigid2d.h"
#include "alper/localizers/tpt/tpt.h"

namespace alper::apps {
namespace {

double Ms(Clock::time_point t0) { return 1e3 * Since(t0); }

struct BenchArgs {
  std::string dataset;
  int repeat = 20;
  int targets = 5;
  std::string only = "all";
};

void RunBench(const BenchArgs& a) {
  std::string dir = a.dataset.empty() ? SourceDir() + "/datasets/tpt_small" : a.dataset;
  if (!std::filesystem::exists(dir + "/manifest.json"))
    throw Error(dir + ": no dataset; render the standard one with `alper generate --scene " +
                SourceDir() + "/tests/localizers/tpt/scenes/tpt_small.json --out " + dir + "`");
  cv::setNumThreads(1);  // comparable, repeatable
  const Dataset dataset = Dataset::Open(dir);
  if (dataset.frame_count() < 2) throw Error(dir + ": needs at least 2 frames");
  const tpt::TptOptions options;
  const tpt::TptFactory factory(dataset, options);
  // Noise-independent inputs, loaded (and cached) before any timing.
  const auto f0 = factory.Frame(0), f1 = factory.Frame(1);
  const auto& candidates = factory.Candidates(0).tie_candidates;
  if (candidates.empty()) throw Error(dir + ": no rock visible in frame 0 to track");

  // The targets: the rocks the operator can pick in frame 0 (cycled to
  // `targets`), their templates, and their predicted place in frame 1.
  const CameraModel& cam = dataset.calib().camera;
  const Pose3 cam1 = dataset.WorldFromCamera(1, dataset.poses()[1].world_from_rover).Inverse();
  std::vector<tpt::FeatureTemplate> templates;
  std::vector<tpt::TrackRequest> requests;
  std::vector<loc::Correspondence2d> corr;
  templates.reserve(a.targets);
  for (int i = 0; i < a.targets; ++i) {
    const tpt::VisibleRock& v = candidates[i % candidates.size()];
    const Eigen::Vector3d p1 = cam1 * Eigen::Vector3d(v.rock.x, v.rock.y, v.rock.z + 0.5 * v.rock.height_m);
    templates.push_back(tpt::MakeTemplate(f0->pyramid, v.pixel, v.range_m, 0, options.tracker));
    requests.push_back({&templates.back(), cam.Project(p1) + Eigen::Vector2d(5, -4), p1.z()});
    loc::Correspondence2d c;
    c.src = Eigen::Vector2d(v.rock.x, v.rock.y) + Eigen::Vector2d(0.1 * (i % 3), -0.05 * (i % 2));
    c.dst = Eigen::Vector2d(v.rock.x, v.rock.y);
    c.src_covariance = 0.04 * Eigen::Matrix2d::Identity();
    c.dst_covariance = 0.01 * Eigen::Matrix2d::Identity();
    corr.push_back(c);
  }
  if (candidates.size() < 2) corr.push_back({Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 0)});
  loc::Rigid2dFitOptions fit_options;
  fit_options.use_pivot = true;
  fit_options.scale_covariance_by_residuals = true;

  const cv::Mat1b left1 = f1->pyramid[0];
  double pyramid_ms = 0, track_ms = 0, measure_ms = 0, fit_ms = 0;
  int found = 0;
  const bool all = a.only == "all";
  for (int r = 0; r < a.repeat; ++r) {
    if (all || a.only == "track") {
      auto t0 = Clock::now();
      const std::vector<cv::Mat1b> pyramid = tpt::BuildPyramid(left1, options.tracker.pyramid_levels);
      pyramid_ms += Ms(t0);
      t0 = Clock::now();
      const auto results = tpt::TrackFeatures(pyramid, requests, options.tracker);
      track_ms += Ms(t0);
      t0 = Clock::now();
      for (const auto& res : results) {
        if (!res.found) continue;
        ++found;
        tpt::MeasureLandmark(*f1, res.pixel, options.measure, options.tracker.tracking_sigma_px,
                             options.tracker.min_range_m, options.tracker.max_range_m);
      }
      measure_ms += Ms(t0);
    }
    if (all || a.only == "estimate") {
      const auto t0 = Clock::now();
      const loc::Rigid2dFit fit = loc::FitRigid2d(corr, fit_options);
      fit_ms += Ms(t0);
      if (!fit.success) throw Error("bench tpt: the fit failed: " + fit.message);
    }
  }
  // Whole acquisitions of a run (tracking, measurement, fit, creation) along
  // the dataset, operator noise 10 px.
  double process_ms = 0;
  int frames = 0;
  tpt::TptRunStats stats;
  if (all || a.only == "run") {
    for (int f = 0; f < dataset.frame_count(); ++f) factory.Frame(f);  // load outside the timing
    const int runs = a.only == "run" ? a.repeat : 1;
    for (int r = 0; r < runs; ++r) {
      Rng rng(static_cast<uint64_t>(r));
      auto run = factory.NewTptRun(0, rng, {10.0, 0.0});
      for (int f = 0; f < dataset.frame_count(); ++f) {
        loc::LocalizerInput in;
        in.frame = f;
        in.world_from_rover = dataset.poses()[f].world_from_rover.ToPose2();
        in.covariance = Eigen::Vector3d(1, 1, 0.003).asDiagonal();
        const auto t0 = Clock::now();
        run->Process(in);
        process_ms += Ms(t0);
        ++frames;
      }
      stats = run->stats();
    }
  }
  const double n = a.repeat;
  std::printf("bench tpt: %s, %dx%d, %d target(s), %d pyramid level(s), %d cycle(s), 1 OpenCV thread\n",
              dataset.name().c_str(), cam.width, cam.height, a.targets,
              options.tracker.pyramid_levels, a.repeat);
  if (all || a.only == "track") {
    std::printf("  tracking step (%d targets)\n", a.targets);
    std::printf("    pyramid          %8.3f ms\n", pyramid_ms / n);
    std::printf("    ZNCC search      %8.3f ms (%.1f of %d found)\n", track_ms / n, found / n, a.targets);
    std::printf("    landmarks 3D     %8.3f ms\n", measure_ms / n);
    std::printf("    total            %8.3f ms\n", (pyramid_ms + track_ms + measure_ms) / n);
  }
  if (all || a.only == "estimate")
    std::printf("  pose estimate (%zu tie-points) %8.3f ms\n", corr.size(), fit_ms / n);
  if (frames > 0)
    std::printf("  whole acquisition (run of %d frames: %d tracked, %d created) %8.3f ms/frame\n",
                dataset.frame_count(), stats.tracked, stats.created, process_ms / frames);
}

}  // namespace

void AddTptBenchCommand(CLI::App& app) {
  auto a = std::make_shared<BenchArgs>();
  auto* cmd = BenchSubcommand(app, "tpt", "TPT: tracking step of 5 targets, pose estimate, whole acquisitions");
  cmd->add_option("--dataset", a->dataset, "dataset (default: <source>/datasets/tpt_small)");
  cmd->add_option("--repeat", a->repeat, "cycles")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--targets", a->targets, "tracked targets")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--only", a->only, "all | track | estimate | run (for instruction counts)")
      ->check(CLI::IsMember({"all", "track", "estimate", "run"}))
      ->capture_default_str();
  cmd->callback([a] { RunBench(*a); });
}

}  // namespace alper::apps
