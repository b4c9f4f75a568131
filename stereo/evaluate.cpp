#include "alper/stereo/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "alper/core/error.h"
#include "alper/core/stats.h"
#include "alper/stereo/cloud.h"

namespace alper::stereo {
DisparityScore ScoreDisparity(const cv::Mat1f& d, const cv::Mat1f& gt) {
  if (d.size() != gt.size())
    throw Error("disparity score: disparity and ground truth differ in size");
  DisparityScore s;
  long bad1 = 0, bad2 = 0, in1 = 0;
  double sq = 0;
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c) {
      const float g = gt(r, c);
      if (!(g > 0)) continue;
      ++s.gt_valid;
      const float v = d(r, c);
      if (!std::isfinite(v)) continue;
      ++s.returned;
      const double e = std::abs(v - g);
      bad1 += e > 1;
      bad2 += e > 2;
      if (e <= 1) sq += e * e, ++in1;
    }
  if (s.gt_valid > 0) {
    s.density = double(s.returned) / s.gt_valid;
    s.bad1_all = double(bad1 + s.gt_valid - s.returned) / s.gt_valid;
    s.bad2_all = double(bad2 + s.gt_valid - s.returned) / s.gt_valid;
  }
  if (s.returned > 0) {
    s.bad1_returned = double(bad1) / s.returned;
    s.bad2_returned = double(bad2) / s.returned;
  }
  if (in1 > 0) s.rms_inlier_px = std::sqrt(sq / in1);
  return s;
}

cv::Mat1f DisparityFromDepth(const cv::Mat1f& depth, const CameraModel& camera) {
  cv::Mat1f out(depth.size(), std::numeric_limits<float>::quiet_NaN());
  const double fb = camera.fx * camera.baseline_m;
  for (int r = 0; r < depth.rows; ++r)
    for (int c = 0; c < depth.cols; ++c) {
      const float z = depth(r, c);
      if (std::isfinite(z) && z > 0) out(r, c) = static_cast<float>(fb / z);
    }
  return out;
}

std::vector<RangeBin> DepthErrorByRange(const cv::Mat1f& d, const cv::Mat1f& gt_depth,
                                        const CameraModel& camera, double sigma_d,
                                        const std::vector<double>& edges) {
  if (d.size() != gt_depth.size()) throw Error("depth error: disparity and depth differ in size");
  if (edges.size() < 2) throw Error("depth error: need at least two bin edges");
  const size_t nb = edges.size() - 1;
  std::vector<RangeBin> bins(nb);
  std::vector<double> sq(nb, 0), sqd(nb, 0), sqz(nb, 0);
  std::vector<long> outl(nb, 0), in(nb, 0);
  const double fb = camera.fx * camera.baseline_m;
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c) {
      const float z = gt_depth(r, c);
      if (!(std::isfinite(z) && z > 0)) continue;
      const auto it = std::upper_bound(edges.begin(), edges.end(), double(z));
      if (it == edges.begin() || it == edges.end()) continue;
      const size_t b = (it - edges.begin()) - 1;
      ++bins[b].pixels;
      sqz[b] += double(z) * z;
      const float v = d(r, c);
      if (!std::isfinite(v) || v <= 0) continue;
      ++bins[b].returned;
      const double ed = v - fb / z;
      if (std::abs(ed) > 2) {
        ++outl[b];
        continue;
      }
      const double ez = fb / v - z;
      sq[b] += ez * ez;
      sqd[b] += ed * ed;
      ++in[b];
    }
  for (size_t b = 0; b < nb; ++b) {
    RangeBin& o = bins[b];
    o.lo_m = edges[b];
    o.hi_m = edges[b + 1];
    if (o.returned > 0) o.outlier_rate = double(outl[b]) / o.returned;
    if (in[b] > 0) {
      o.rms_error_m = std::sqrt(sq[b] / in[b]);
      o.rms_disparity_px = std::sqrt(sqd[b] / in[b]);
    }
    if (o.pixels > 0) {
      const double zr = std::sqrt(sqz[b] / o.pixels);
      o.model_sigma_m = zr * zr * sigma_d / fb;
    }
  }
  return bins;
}

DemScore ScoreDem(const LocalDem& dem, const LocalDem& truth, double flat_max_spread_m,
                  double flat_max_slope) {
  if (!(dem.georef == truth.georef)) throw Error("DEM score: the DEMs have different grids");
  DemScore s;
  std::vector<double> abs_dh;
  double sum = 0, sq_flat = 0;
  const cv::Mat1f& t = truth.mean;
  const double res = truth.georef.resolution_m;
  for (int r = 0; r < t.rows; ++r)
    for (int c = 0; c < t.cols; ++c) {
      const float h = dem.mean(r, c);
      if (!std::isfinite(t(r, c))) {
        s.extra_cells += std::isfinite(h);
        continue;
      }
      ++s.truth_cells;
      if (!std::isfinite(h)) continue;
      ++s.common_cells;
      const double dh = h - t(r, c);
      abs_dh.push_back(std::abs(dh));
      sum += dh;
      if (r == 0 || c == 0 || r + 1 == t.rows || c + 1 == t.cols) continue;
      const float gx = (t(r, c + 1) - t(r, c - 1)) / (2 * res);
      const float gy = (t(r - 1, c) - t(r + 1, c)) / (2 * res);
      if (truth.spread(r, c) <= flat_max_spread_m && std::hypot(gx, gy) <= flat_max_slope) {
        ++s.flat_cells;
        sq_flat += dh * dh;
      }
    }
  if (s.truth_cells > 0) s.coverage = double(s.common_cells) / s.truth_cells;
  if (!abs_dh.empty()) {
    s.median_abs_dh_m = Quantile(abs_dh, 0.5);
    s.p95_abs_dh_m = Quantile(abs_dh, 0.95);
    s.bias_m = sum / abs_dh.size();
  }
  if (s.flat_cells > 0) s.rmse_flat_m = std::sqrt(sq_flat / s.flat_cells);
  return s;
}

LocalDem TruthDem(const cv::Mat1f& gt_depth, const CameraModel& camera,
                  const Pose3& frame_from_camera, const Georef& grid, const std::string& frame,
                  const CloudOptions& cloud_options, int min_count) {
  // The GT disparity through the same triangulation keeps the same depth limits.
  const PointCloud cloud =
      DisparityToCloud(DisparityFromDepth(gt_depth, camera), camera, frame_from_camera, cloud_options);
  return GridCloud(cloud, grid, min_count, frame);
}

}  // namespace alper::stereo
