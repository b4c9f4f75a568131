#include "alper/stereo/dem.h"

#include <cmath>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/json_io.h"

namespace alper::stereo {
namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
}  // namespace

Raster LocalDem::Height() const {
  Raster r;
  r.georef = georef;
  r.data = mean;
  return r;
}

int LocalDem::ValidCells() const {
  int n = 0;
  for (int r = 0; r < mean.rows; ++r)
    for (int c = 0; c < mean.cols; ++c) n += std::isfinite(mean(r, c)) ? 1 : 0;
  return n;
}

Eigen::Vector2d GridCenter(const Pose3& frame_from_camera, const Pose3& frame_from_rover,
                           double center_distance_m) {
  Eigen::Vector3d axis = frame_from_camera.rotation * Eigen::Vector3d::UnitZ();
  Eigen::Vector2d dir(axis.x(), axis.y());
  if (dir.norm() < 1e-6) {  // camera looking straight down: use the rover heading
    const Eigen::Vector3d x = frame_from_rover.rotation * Eigen::Vector3d::UnitX();
    dir = {x.x(), x.y()};
  }
  dir.normalize();
  return frame_from_rover.translation.head<2>() + center_distance_m * dir;
}

Georef MakeDemGrid(const Eigen::Vector2d& center, const DemOptions& o, double cell_m,
                   double snap_m) {
  Georef g;
  g.resolution_m = cell_m;
  g.width = static_cast<int>(std::lround(o.size_x_m / cell_m));
  g.height = static_cast<int>(std::lround(o.size_y_m / cell_m));
  g.x0 = std::round((center.x() - 0.5 * o.size_x_m) / snap_m) * snap_m;
  g.y0 = std::round((center.y() + 0.5 * o.size_y_m) / snap_m) * snap_m;
  g.Validate("DEM grid");
  return g;
}

LocalDem GridCloud(const PointCloud& cloud, const Georef& grid, int min_count,
                   const std::string& frame) {
  grid.Validate("DEM grid");
  const int w = grid.width, h = grid.height;
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<int> count(n, 0);
  std::vector<double> sum(n, 0.0), sum2(n, 0.0);
  std::vector<float> lo(n, std::numeric_limits<float>::infinity());
  std::vector<float> hi(n, -std::numeric_limits<float>::infinity());
  const double inv = 1.0 / grid.resolution_m;
  for (const Eigen::Vector3f& p : cloud.points) {
    const double fc = (p.x() - grid.x0) * inv, fr = (grid.y0 - p.y()) * inv;
    if (!(fc >= 0 && fr >= 0 && fc < w && fr < h)) continue;
    const size_t i = static_cast<size_t>(fr) * w + static_cast<size_t>(fc);
    const float z = p.z();
    ++count[i];
    sum[i] += z;
    sum2[i] += static_cast<double>(z) * z;
    lo[i] = std::min(lo[i], z);
    hi[i] = std::max(hi[i], z);
  }
  LocalDem dem;
  dem.frame = frame;
  dem.georef = grid;
  dem.mean = cv::Mat1f(h, w, kNaN);
  dem.min = cv::Mat1f(h, w, kNaN);
  dem.max = cv::Mat1f(h, w, kNaN);
  dem.spread = cv::Mat1f(h, w, kNaN);
  dem.count = cv::Mat1f(h, w, 0.0f);
  dem.filled = cv::Mat1b(h, w, uchar(0));
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const size_t i = static_cast<size_t>(r) * w + c;
      dem.count(r, c) = static_cast<float>(count[i]);
      if (count[i] < min_count || count[i] == 0) continue;
      const double m = sum[i] / count[i];
      const double var = std::max(0.0, sum2[i] / count[i] - m * m);
      dem.mean(r, c) = static_cast<float>(m);
      dem.min(r, c) = lo[i];
      dem.max(r, c) = hi[i];
      dem.spread(r, c) = static_cast<float>(std::sqrt(var));
    }
  return dem;
}

int FillSmallHoles(LocalDem* dem, int max_cells) {
  if (max_cells <= 0 || dem->empty()) return 0;
  cv::Mat1b nodata(dem->mean.size());
  for (int r = 0; r < nodata.rows; ++r)
    for (int c = 0; c < nodata.cols; ++c) nodata(r, c) = std::isfinite(dem->mean(r, c)) ? 0 : 1;
  cv::Mat1i labels;
  cv::Mat stats, centroids;
  const int n = cv::connectedComponentsWithStats(nodata, labels, stats, centroids, 4, CV_32S);
  const int w = nodata.cols, h = nodata.rows;
  std::vector<std::vector<cv::Point>> holes(n);
  std::vector<char> fill(n, 0);
  for (int l = 1; l < n; ++l) {
    const int x = stats.at<int>(l, cv::CC_STAT_LEFT), y = stats.at<int>(l, cv::CC_STAT_TOP);
    const int bw = stats.at<int>(l, cv::CC_STAT_WIDTH), bh = stats.at<int>(l, cv::CC_STAT_HEIGHT);
    fill[l] = x > 0 && y > 0 && x + bw < w && y + bh < h &&
              stats.at<int>(l, cv::CC_STAT_AREA) <= max_cells;
  }
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (fill[labels(r, c)] && labels(r, c) > 0) holes[labels(r, c)].push_back({c, r});
  const int dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
  int filled = 0;
  cv::Mat1f& m = dem->mean;
  for (int l = 1; l < n; ++l) {
    if (!fill[l]) continue;
    // Start from the mean of the valid cells around the hole.
    double s = 0;
    int k = 0;
    for (const cv::Point& p : holes[l])
      for (int i = 0; i < 4; ++i) {
        const float v = m(p.y + dr[i], p.x + dc[i]);  // enclosed: neighbours are inside
        if (std::isfinite(v)) s += v, ++k;
      }
    const float start = k > 0 ? static_cast<float>(s / k) : 0.0f;
    for (const cv::Point& p : holes[l]) m(p) = start;
    // Gauss-Seidel on the Laplace equation, the valid cells as boundary.
    const int iterations = 4 * static_cast<int>(std::sqrt(holes[l].size())) + 10;
    for (int it = 0; it < iterations; ++it)
      for (const cv::Point& p : holes[l]) {
        float acc = 0;
        for (int i = 0; i < 4; ++i) acc += m(p.y + dr[i], p.x + dc[i]);
        m(p) = 0.25f * acc;
      }
    for (const cv::Point& p : holes[l]) dem->filled(p) = 1;
    filled += static_cast<int>(holes[l].size());
  }
  return filled;
}

void WriteDem(const std::string& base, const LocalDem& dem) {
  cv::Mat1f filled;
  dem.filled.convertTo(filled, CV_32F);
  WriteExr(base + ".exr", {{"mean", dem.mean},
                           {"min", dem.min},
                           {"max", dem.max},
                           {"spread", dem.spread},
                           {"count", dem.count},
                           {"filled", filled}});
  nlohmann::json j = GeorefToJson(dem.georef);
  j["frame"] = dem.frame;
  j["layers"] = {{"mean", "m, mean height of the cell's points, NaN = no data"},
                 {"min", "m"}, {"max", "m"}, {"spread", "m, standard deviation of the heights"},
                 {"count", "points in the cell"}, {"filled", "1 where mean was hole-filled"}};
  SaveJsonFileAtomic(base + ".json", j);
}

LocalDem ReadDem(const std::string& base) {
  const std::string json_path = base + ".json", exr = base + ".exr";
  const nlohmann::json j = LoadJsonFile(json_path);
  LocalDem dem;
  dem.georef = GeorefFromJson(j, json_path);
  dem.frame = JsonGet<std::string>(j, "frame", json_path);
  dem.mean = ReadExr(exr, "mean");
  dem.min = ReadExr(exr, "min");
  dem.max = ReadExr(exr, "max");
  dem.spread = ReadExr(exr, "spread");
  dem.count = ReadExr(exr, "count");
  cv::Mat1f filled = ReadExr(exr, "filled");
  filled.convertTo(dem.filled, CV_8U);
  if (dem.mean.cols != dem.georef.width || dem.mean.rows != dem.georef.height)
    throw Error(exr + ": " + std::to_string(dem.mean.cols) + "x" + std::to_string(dem.mean.rows) +
                " cells, " + json_path + " says " + std::to_string(dem.georef.width) + "x" +
                std::to_string(dem.georef.height));
  return dem;
}

}  // namespace alper::stereo
