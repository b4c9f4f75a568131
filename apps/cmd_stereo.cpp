// `alper stereo`, `alper stereo-pair` and `alper stereo-eval`: argument
// parsing around the stereo library (stereo/).
#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/apps/commands.h"
#include "alper/core/dataset.h"
#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/stereo/disparity.h"
#include "alper/stereo/evaluate.h"
#include "alper/stereo/pair.h"
#include "alper/stereo/products.h"

namespace alper::apps {
namespace {


stereo::StereoOptions LoadOptions(const std::string& path) {
  if (path.empty()) return {};
  return stereo::StereoOptions::FromJson(LoadJsonFile(path), path);
}

// "A:B" (B exclusive, either side may be empty) within [0, n).
void ParseFrames(const std::string& spec, int n, int* first, int* last) {
  *first = 0;
  *last = n;
  if (spec.empty()) return;
  const size_t colon = spec.find(':');
  try {
    if (colon == std::string::npos) {
      *first = std::stoi(spec);
      *last = *first + 1;
    } else {
      if (colon > 0) *first = std::stoi(spec.substr(0, colon));
      if (colon + 1 < spec.size()) *last = std::stoi(spec.substr(colon + 1));
    }
  } catch (const std::exception&) {
    throw Error("--frames '" + spec + "': expected A:B (frame numbers)");
  }
  if (*first < 0 || *last > n || *first >= *last)
    throw Error("--frames '" + spec + "': not a non-empty range within 0:" + std::to_string(n));
}

struct PairArgs {
  std::string left, right, calib, out, gt, options;
  double fx = 0, fy = 0, cx = NAN, cy = NAN, baseline_m = 0;
  int max_disparity = 0;
  double scale = 1.0, gt_scale = 1.0;
  bool no_rect_check = false;
};

void RunStereoPair(const PairArgs& a) {
  stereo::StereoOptions options = LoadOptions(a.options);
  if (a.max_disparity > 0) options.disparity.num_disparities = (a.max_disparity + 15) / 16 * 16;
  stereo::PairCalibration calib;
  if (!a.calib.empty()) {
    calib = stereo::ReadPairCalibration(a.calib);
  } else {
    if (!(a.fx > 0) || !(a.baseline_m > 0) || !std::isfinite(a.cx) || !std::isfinite(a.cy))
      throw Error("stereo-pair: give --calib CALIB.json, or --fx --cx --cy --baseline-m "
                  "(and optionally --fy) for a rectified pair");
    calib.rectified = true;
    calib.fx = a.fx;
    calib.fy = a.fy > 0 ? a.fy : a.fx;
    calib.cx = a.cx;
    calib.cy = a.cy;
    calib.baseline_m = a.baseline_m;
  }
  options.Check();
  cv::Mat1b left = stereo::ReadGrayImage(a.left), right = stereo::ReadGrayImage(a.right);
  const std::string what = a.left + " / " + a.right;
  if (!(a.scale > 0 && a.scale <= 1)) throw Error("--scale must be in (0, 1]");
  if (a.scale != 1.0) {
    if (left.size() != right.size()) stereo::PreparePair(left, right, calib, what);  // the error
    cv::resize(left, left, cv::Size(), a.scale, a.scale, cv::INTER_AREA);
    cv::resize(right, right, cv::Size(), a.scale, a.scale, cv::INTER_AREA);
    if (!calib.rectified) throw Error("--scale is only supported for rectified pairs");
    calib.fx *= a.scale, calib.fy *= a.scale;
    calib.cx = (calib.cx + 0.5) * a.scale - 0.5, calib.cy = (calib.cy + 0.5) * a.scale - 0.5;
    calib.width = calib.height = 0;
  }
  const stereo::RectifiedPair pair = stereo::PreparePair(left, right, calib, what);
  if (!pair.was_rectified && !a.no_rect_check) {
    const auto check = stereo::RequireRectified(pair.left, pair.right, 1.0, what);
    std::printf("rectification check: median |dv| %.2f px over %d matches\n",
                check.median_abs_dv_px, check.matches);
  }
  const stereo::PairProducts p = stereo::ComputePair(pair, calib.rover_from_camera, options, what);
  stereo::WritePairProducts(a.out, p, options);
  const long valid = cv::countNonZero(p.disparity == p.disparity);
  std::printf("%s: disparity %dx%d, %ld valid px (%.1f %%), %.0f ms%s\n", a.out.c_str(),
              p.disparity.cols, p.disparity.rows, valid, 100.0 * valid / p.disparity.total(),
              1e3 * p.timings.disparity_s,
              p.rover ? "; cloud, DEM and ortho in the rover frame" : "");
  if (!a.gt.empty()) {
    cv::Mat gt8 = stereo::ReadGrayImage(a.gt);
    cv::Mat1f gt;
    gt8.convertTo(gt, CV_32F, a.gt_scale);
    if (a.scale != 1.0) {
      // Nearest sampling keeps unknown (0) pixels unknown; disparities scale with the image.
      cv::Mat1f small;
      cv::resize(gt, small, p.disparity.size(), 0, 0, cv::INTER_NEAREST);
      gt = small * a.scale;
    }
    if (gt.size() != p.disparity.size())
      throw Error(a.gt + ": ground truth is " + std::to_string(gt.cols) + "x" +
                  std::to_string(gt.rows) + " px, the disparity " +
                  std::to_string(p.disparity.cols) + "x" + std::to_string(p.disparity.rows));
    const stereo::DisparityScore s = stereo::ScoreDisparity(p.disparity, gt);
    std::printf("vs %s: density %.1f %%, bad-2px on returned %.2f %%, bad-1px on returned %.2f %%, "
                "bad-2px all %.2f %%, bad-1px all %.2f %%, RMS inliers %.3f px\n",
                a.gt.c_str(), 100 * s.density, 100 * s.bad2_returned, 100 * s.bad1_returned,
                100 * s.bad2_all, 100 * s.bad1_all, s.rms_inlier_px);
  }
}

void AddStereoPair(CLI::App& app) {
  auto a = std::make_shared<PairArgs>();
  auto* cmd = app.add_subcommand(
      "stereo-pair", "Disparity (and cloud, DEM, ortho when the calibration gives "
                     "rover_from_camera) of one pair of real images");
  cmd->add_option("LEFT", a->left, "left image")->required();
  cmd->add_option("RIGHT", a->right, "right image")->required();
  cmd->add_option("--calib", a->calib, "calibration JSON (docs/stereo.md)");
  cmd->add_option("--fx", a->fx, "rectified pair: focal length, px");
  cmd->add_option("--fy", a->fy, "rectified pair: focal length, px (default fx)");
  cmd->add_option("--cx", a->cx, "rectified pair: principal point x, px");
  cmd->add_option("--cy", a->cy, "rectified pair: principal point y, px");
  cmd->add_option("--baseline-m", a->baseline_m, "rectified pair: baseline, m");
  cmd->add_option("--max-disparity", a->max_disparity,
                  "search range, px (rounded up to 16; default from disparity.min_depth_m)");
  cmd->add_option("--out", a->out, "output folder")->required();
  cmd->add_option("--options", a->options, "stereo options JSON (docs/stereo.md)");
  cmd->add_option("--scale", a->scale, "resize both images by this factor first (0..1]");
  cmd->add_option("--gt", a->gt, "ground-truth disparity image (0 = unknown) to score against");
  cmd->add_option("--gt-scale", a->gt_scale, "disparity per grey level of --gt (at full size)");
  cmd->add_flag("--no-rect-check", a->no_rect_check,
                "skip the vertical-offset check of a pair given as rectified");
  cmd->callback([a] { RunStereoPair(*a); });
}

void AddStereoDataset(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "stereo", "Stereo products of every frame of a dataset, cached in DIR/derived/stereo/<key>");
  auto dir = std::make_shared<std::string>();
  auto frames = std::make_shared<std::string>();
  auto options_path = std::make_shared<std::string>();
  auto threads = std::make_shared<int>(0);
  auto quiet = std::make_shared<bool>(false);
  cmd->add_option("DIR", *dir, "dataset folder")->required();
  cmd->add_option("--frames", *frames, "frames A:B (B exclusive)");
  cmd->add_option("--options", *options_path, "stereo options JSON (docs/stereo.md)");
  cmd->add_option("--threads", *threads, "worker threads (0 = all cores)");
  cmd->add_flag("--quiet", *quiet, "no progress bar");
  cmd->callback([=] {
    const stereo::StereoOptions options = LoadOptions(*options_path);
    const Dataset d = Dataset::Open(*dir);
    int first, last;
    ParseFrames(*frames, d.frame_count(), &first, &last);
    cv::setNumThreads(1);  // parallel over frames instead
    const auto t0 = Clock::now();
    const int computed = stereo::ComputeDataset(d, first, last, options, *threads, !*quiet);
    std::printf("%s: %d frame(s) computed, %d already cached (%.1f s)\n",
                stereo::CacheDir(d, options).c_str(), computed, last - first - computed,
                Since(t0));
  });
}

// Accuracy of the products of a dataset against its ground-truth depth.
void AddStereoEval(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "stereo-eval", "Accuracy of disparity and DEM against the dataset's ground-truth depth");
  auto dir = std::make_shared<std::string>();
  auto frames = std::make_shared<std::string>();
  auto options_path = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  cmd->add_option("DIR", *dir, "dataset folder")->required();
  cmd->add_option("--frames", *frames, "frames A:B (B exclusive)");
  cmd->add_option("--options", *options_path, "stereo options JSON");
  cmd->add_option("--out", *out, "also write the figures as JSON here");
  cmd->callback([=] {
    const stereo::StereoOptions options = LoadOptions(*options_path);
    const Dataset d = Dataset::Open(*dir);
    int first, last;
    ParseFrames(*frames, d.frame_count(), &first, &last);
    const CameraModel& cam = d.calib().camera;
    const std::vector<double> edges = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 15};
    const int nb = static_cast<int>(edges.size()) - 1;
    std::vector<double> sq(nb, 0), sqd(nb, 0), model(nb, 0);
    std::vector<long> in(nb, 0), px(nb, 0), ret(nb, 0);
    long gt_valid = 0, returned = 0;
    double bad1 = 0, bad2 = 0, bad2r = 0;
    std::vector<double> dh_med, dh_p95, flat_rmse, coverage;
    std::vector<long> flat_n;
    for (int f = first; f < last; ++f) {
      const stereo::FrameProducts p = stereo::LoadOrCompute(d, f, options);
      const cv::Mat1f depth = d.LoadDepth(f);
      const auto s = stereo::ScoreDisparity(p.disparity, stereo::DisparityFromDepth(depth, cam));
      gt_valid += s.gt_valid;
      returned += s.returned;
      bad1 += s.bad1_all * s.gt_valid;
      bad2 += s.bad2_all * s.gt_valid;
      bad2r += s.bad2_returned * s.returned;
      const auto bins = stereo::DepthErrorByRange(p.disparity, depth, cam,
                                                  options.cloud.sigma_disparity_px, edges);
      for (int b = 0; b < nb; ++b) {
        const long n = std::lround(bins[b].returned * (1 - bins[b].outlier_rate));
        sq[b] += bins[b].rms_error_m * bins[b].rms_error_m * n;
        sqd[b] += bins[b].rms_disparity_px * bins[b].rms_disparity_px * n;
        model[b] += bins[b].model_sigma_m * bins[b].pixels;
        in[b] += n;
        px[b] += bins[b].pixels;
        ret[b] += bins[b].returned;
      }
      const stereo::LocalDem truth = stereo::TruthDem(
          depth, cam, p.level.frame_from_camera, p.level.dem.georef, "L", options.cloud,
          options.dem.min_count);
      const auto ds = stereo::ScoreDem(p.level.dem, truth);
      coverage.push_back(ds.coverage);
      dh_med.push_back(ds.median_abs_dh_m);
      dh_p95.push_back(ds.p95_abs_dh_m);
      flat_rmse.push_back(ds.rmse_flat_m * ds.rmse_flat_m * ds.flat_cells);
      flat_n.push_back(ds.flat_cells);
    }
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? NAN : s / v.size();
    };
    double fr = 0;
    long fn = 0;
    for (size_t i = 0; i < flat_rmse.size(); ++i) fr += flat_rmse[i], fn += flat_n[i];
    nlohmann::json j;
    j["dataset"] = d.name();
    j["frames"] = {first, last};
    j["key"] = options.Key();
    j["disparity"] = {{"density", double(returned) / gt_valid},
                      {"bad1_all", bad1 / gt_valid},
                      {"bad2_all", bad2 / gt_valid},
                      {"bad2_returned", bad2r / returned}};
    std::printf("%s frames %d:%d [%s]\n", d.name().c_str(), first, last, options.Key().c_str());
    std::printf("disparity: density %.1f %%, bad-1px %.2f %%, bad-2px %.2f %% (invalid counted "
                "as bad, over GT-valid px), bad-2px on returned %.2f %%\n",
                100.0 * returned / gt_valid, 100 * bad1 / gt_valid, 100 * bad2 / gt_valid,
                100 * bad2r / returned);
    std::printf("range bin   GT px   returned  RMS dZ (m)  model sZ (m)  RMS dd (px)\n");
    j["range_bins"] = nlohmann::json::array();
    for (int b = 0; b < nb; ++b) {
      if (px[b] == 0) continue;
      const double rms = in[b] ? std::sqrt(sq[b] / in[b]) : NAN;
      const double rmsd = in[b] ? std::sqrt(sqd[b] / in[b]) : NAN;
      const double mod = model[b] / px[b];
      std::printf("%4.0f-%-4.0f %8ld %9.1f%% %11.3f %13.3f %12.3f\n", edges[b], edges[b + 1],
                  px[b], 100.0 * ret[b] / px[b], rms, mod, rmsd);
      j["range_bins"].push_back({{"lo_m", edges[b]}, {"hi_m", edges[b + 1]}, {"pixels", px[b]},
                                 {"returned", ret[b]}, {"rms_dz_m", rms}, {"model_sigma_m", mod},
                                 {"rms_dd_px", rmsd}});
    }
    const double flat = fn ? std::sqrt(fr / fn) : NAN;
    std::printf("DEM (L, %.2f m cells) vs DEM of the GT depth: coverage %.1f %%, median |dh| "
                "%.3f m, p95 %.3f m, RMSE near-flat %.3f m (%ld cells)\n",
                options.dem.cell_m, 100 * mean(coverage), mean(dh_med), mean(dh_p95), flat, fn);
    j["dem"] = {{"coverage", mean(coverage)}, {"median_abs_dh_m", mean(dh_med)},
                {"p95_abs_dh_m", mean(dh_p95)}, {"rmse_flat_m", flat}, {"flat_cells", fn}};
    if (!out->empty()) SaveJsonFileAtomic(*out, j);
  });
}

}  // namespace

void AddStereoCommands(CLI::App& app) {
  AddStereoDataset(app);
  AddStereoPair(app);
  AddStereoEval(app);
}

}  // namespace alper::apps
