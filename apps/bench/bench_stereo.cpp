// `alper bench stereo`: the stereo pipeline on a synthetic 640x512 pair, beside
// bare OpenCV SGBM in the same run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>

#include "alper/apps/commands.h"
#include "alper/core/json_io.h"
#include "alper/stereo/disparity.h"
#include "alper/stereo/options.h"
#include "alper/stereo/products.h"
#include "alper/testing/stereo/synthetic.h"

namespace alper::apps {
namespace {

// Out of line so that callgrind reports its inclusive cost on its own.
__attribute__((noinline)) void BareSgbm(cv::StereoSGBM& sgbm, const cv::Mat& left,
                                        const cv::Mat& right, cv::Mat* d16) {
  sgbm.compute(left, right, *d16);
}

__attribute__((noinline)) stereo::GroundProducts Pipeline(
    const stereo::SyntheticPair& pair, const CameraModel& cam, const Pose3& rover_from_camera,
    const Eigen::Vector2d& center, const stereo::StereoOptions& options, int ndisp,
    stereo::StereoTimings* t) {
  const auto t0 = Clock::now();
  const cv::Mat1f disp = stereo::ComputeDisparity(pair.left, pair.right, options.disparity, ndisp);
  t->disparity_s += Since(t0);
  return stereo::ComputeGround(disp, pair.left, cam, rover_from_camera, center, "R", options, t);
}

}  // namespace

void AddStereoBenchCommand(CLI::App& app) {
  auto* cmd = BenchSubcommand(app, "stereo",
                              "Disparity, cloud, DEM and ortho of a 640x512 pair vs bare SGBM");
  auto repeat = std::make_shared<int>(3);
  auto only = std::make_shared<std::string>("both");
  auto threads = std::make_shared<int>(1);
  auto options_path = std::make_shared<std::string>();
  cmd->add_option("--repeat", *repeat, "cycles")->check(CLI::PositiveNumber);
  cmd->add_option("--only", *only, "both | pipeline | bare (for instruction counts)")
      ->check(CLI::IsMember({"both", "pipeline", "bare"}));
  cmd->add_option("--threads", *threads, "OpenCV threads (default 1: comparable, repeatable)");
  cmd->add_option("--options", *options_path, "stereo options JSON");
  cmd->callback([=] {
    const stereo::StereoOptions options =
        options_path->empty() ? stereo::StereoOptions() : stereo::StereoOptions::FromJson(LoadJsonFile(*options_path), *options_path);
    cv::setNumThreads(*threads);
    // The standard input: the synthetic terrain seen by the generator's default bench.
    const CameraModel cam = stereo::SyntheticCamera(640, 512);
    const Pose3 rover_from_camera = stereo::SyntheticRoverFromCamera();
    const stereo::SyntheticPair pair =
        stereo::RenderSyntheticPair(stereo::SyntheticTerrain{}, cam, rover_from_camera);
    const int ndisp = options.disparity.NumDisparities(cam.fx, cam.baseline_m);
    const auto sgbm = stereo::MakeSgbm(options.disparity, ndisp);
    const Eigen::Vector2d center =
        stereo::GridCenter(rover_from_camera, Pose3(), options.dem.center_distance_m);
    double bare_s = 0, bare_min = 1e9, pipe_min = 1e9;
    stereo::StereoTimings t;
    size_t points = 0;
    for (int i = 0; i < *repeat; ++i) {
      if (*only != "pipeline") {
        const auto t0 = Clock::now();
        cv::Mat d16;
        BareSgbm(*sgbm, pair.left, pair.right, &d16);
        const double dt = Since(t0);
        bare_s += dt;
        bare_min = std::min(bare_min, dt);
      }
      if (*only != "bare") {
        const double before = t.total_s();
        points = Pipeline(pair, cam, rover_from_camera, center, options, ndisp, &t).cloud.points.size();
        pipe_min = std::min(pipe_min, t.total_s() - before);
      }
    }
    const double n = *repeat;
    std::printf("bench stereo: 640x512, %d disparities, mode %s, %d cycle(s), %d OpenCV thread(s)\n",
                ndisp, options.disparity.mode.c_str(), *repeat, cv::getNumThreads());
    if (*only != "bare")
      std::printf("  disparity %8.2f ms\n  cloud     %8.2f ms (%zu points)\n  dem       %8.2f ms\n"
                  "  ortho     %8.2f ms\n  pipeline  %8.2f ms\n",
                  1e3 * t.disparity_s / n, 1e3 * t.cloud_s / n, points, 1e3 * t.dem_s / n,
                  1e3 * t.ortho_s / n, 1e3 * t.total_s() / n);
    if (*only != "pipeline") std::printf("  bare SGBM %8.2f ms\n", 1e3 * bare_s / n);
    if (*only == "both")
      std::printf("  ratio pipeline / bare SGBM = %.3f on means, %.3f on the fastest cycles "
                  "(target <= 1.3)\n",
                  t.total_s() / bare_s, pipe_min / bare_min);
  });
}


}  // namespace alper::apps
