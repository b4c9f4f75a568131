#include "alper/stereo/products.h"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/json_io.h"
#include "alper/core/parallel.h"
#include "alper/core/progress.h"
#include "alper/stereo/disparity.h"

namespace alper::stereo {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

nlohmann::json PoseToJson(const Pose3& p) {
  const Eigen::Matrix4d m = p.Matrix();
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

const FramePose& PoseOf(const Dataset& dataset, int frame) {
  if (frame < 0 || frame >= dataset.frame_count())
    throw Error(dataset.dir() + ": frame " + std::to_string(frame) + " out of range 0.." +
                std::to_string(dataset.frame_count() - 1));
  const FramePose& p = dataset.poses()[frame];
  if (p.frame != frame)
    throw Error(dataset.Path(DatasetPaths::Poses()) + ": row " + std::to_string(frame) +
                " is frame " + std::to_string(p.frame));
  return p;
}

// Everything of FrameProducts but the images and the products.
FrameProducts FrameHeader(const Dataset& dataset, int frame, const StereoOptions& options) {
  FrameProducts p;
  p.frame = frame;
  p.key = options.Key();
  p.camera = dataset.calib().camera;
  if (!p.camera.rectified)
    throw Error(dataset.Path(DatasetPaths::Calib()) +
                ": \"rectified\" is false; dataset pairs must be rectified");
  const FramePose& pose = PoseOf(dataset, frame);  // checks the frame number first
  p.rover_from_camera = dataset.Ptu(frame).rover_from_camera;
  p.level_from_rover = LevelFromRover(pose.world_from_rover);
  return p;
}

GroundProducts LevelProducts(const FrameProducts& p, const StereoOptions& options,
                             StereoTimings* timings) {
  const Pose3 level_from_camera = p.level_from_rover * p.rover_from_camera;
  const Eigen::Vector2d center =
      GridCenter(level_from_camera, p.level_from_rover, options.dem.center_distance_m);
  return ComputeGround(p.disparity, p.left, p.camera, level_from_camera, center, "L", options,
                       timings);
}

}  // namespace

GroundProducts ComputeGround(const cv::Mat1f& disparity, const cv::Mat1b& left,
                             const CameraModel& camera, const Pose3& frame_from_camera,
                             const Eigen::Vector2d& grid_center, const std::string& frame,
                             const StereoOptions& options, StereoTimings* timings) {
  options.Check();
  GroundProducts g;
  g.frame = frame;
  g.frame_from_camera = frame_from_camera;
  auto t0 = Clock::now();
  g.cloud = DisparityToCloud(disparity, camera, frame_from_camera, options.cloud);
  if (timings) timings->cloud_s += Since(t0);

  t0 = Clock::now();
  const double res_o = options.ortho.orbital_resolution_m;
  const Georef fine = MakeDemGrid(grid_center, options.dem, options.dem.cell_m, res_o);
  const Georef coarse = MakeDemGrid(grid_center, options.dem, res_o, res_o);
  g.dem = GridCloud(g.cloud, fine, options.dem.min_count, frame);
  g.dem_orbital = GridCloud(g.cloud, coarse, options.dem.min_count, frame);
  if (options.dem.fill_max_cells > 0) {
    FillSmallHoles(&g.dem, options.dem.fill_max_cells);
    const int f = options.CoarseFactor();
    FillSmallHoles(&g.dem_orbital, options.dem.fill_max_cells / (f * f));
  }
  if (timings) timings->dem_s += Since(t0);

  t0 = Clock::now();
  g.ortho = RenderOrtho(g.dem, &g.dem_orbital, left, disparity, camera, frame_from_camera,
                        options.cloud);
  g.ortho_orbital =
      DownsampleOrtho(g.ortho, options.CoarseFactor(), options.ortho.min_valid_fraction);
  if (timings) timings->ortho_s += Since(t0);
  return g;
}

Pose3 LevelFromRover(const Pose3& world_from_rover) {
  const double yaw = world_from_rover.Yaw();
  const Eigen::Quaterniond unyaw(Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitZ()));
  return Pose3(unyaw * world_from_rover.rotation, Eigen::Vector3d::Zero());
}

FrameProducts ComputeFrame(const Dataset& dataset, int frame, const StereoOptions& options) {
  options.Check();
  FrameProducts p = FrameHeader(dataset, frame, options);
  p.left = dataset.LoadLeft(frame);
  const cv::Mat1b right = dataset.LoadRight(frame);
  const auto t0 = Clock::now();
  const int ndisp = options.disparity.NumDisparities(p.camera.fx, p.camera.baseline_m);
  p.disparity = ComputeDisparity(p.left, right, options.disparity, ndisp,
                                 dataset.Path(DatasetPaths::FrameDir(frame)));
  p.timings.disparity_s = Since(t0);
  p.level = LevelProducts(p, options, &p.timings);
  return p;
}

std::string CacheDir(const Dataset& dataset, const StereoOptions& options) {
  return (fs::path(dataset.dir()) / "derived" / "stereo" / (options.Key() + "-" + dataset.InputsKey())).string();
}

std::string FrameCacheDir(const Dataset& dataset, const StereoOptions& options, int frame) {
  char name[32];
  std::snprintf(name, sizeof name, "%06d", frame);
  return (fs::path(CacheDir(dataset, options)) / name).string();
}

bool IsCached(const Dataset& dataset, const StereoOptions& options, int frame) {
  return fs::is_regular_file(fs::path(FrameCacheDir(dataset, options, frame)) / "meta.json");
}

namespace {

void WriteFrameCache(const Dataset& dataset, const StereoOptions& options,
                     const FrameProducts& p) {
  const std::string root = CacheDir(dataset, options);
  fs::create_directories(root);
  const fs::path options_file = fs::path(root) / "options.json";
  // One writer per process: the atomic write's temporary name is per process.
  static std::mutex options_mutex;
  {
    std::lock_guard<std::mutex> lock(options_mutex);
    if (!fs::exists(options_file))
      SaveJsonFileAtomic(options_file.string(),
                         {{"key", p.key}, {"version", kStereoAlgorithmVersion},
                          {"options", options.ToJson()}});
  }
  const fs::path final_dir = FrameCacheDir(dataset, options, p.frame);
  std::ostringstream tmp_name;
  tmp_name << ".tmp." << final_dir.filename().string() << "." << ::getpid() << "."
           << std::this_thread::get_id();
  const fs::path tmp = fs::path(root) / tmp_name.str();
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  try {
    WriteExr((tmp / "disparity.exr").string(), p.disparity);
    WriteDem((tmp / "dem_L").string(), p.level.dem);
    WriteDem((tmp / "dem_L_orbital").string(), p.level.dem_orbital);
    WriteOrtho((tmp / "ortho_L").string(), p.level.ortho);
    WriteOrtho((tmp / "ortho_L_orbital").string(), p.level.ortho_orbital);
    const StereoTimings& t = p.timings;
    SaveJsonFileAtomic(
        (tmp / "meta.json").string(),
        {{"frame", p.frame},
         {"key", p.key},
         {"level_from_rover", PoseToJson(p.level_from_rover)},
         {"rover_from_camera", PoseToJson(p.rover_from_camera)},
         {"valid_disparities", cv::countNonZero(p.disparity == p.disparity)},
         {"points", p.level.cloud.points.size()},
         {"max_depth_m", p.level.cloud.max_depth_m},
         {"dem_valid_cells", p.level.dem.ValidCells()},
         {"ortho_orbital_valid_cells", p.level.ortho_orbital.ValidCells()},
         {"timings_s",
          {{"disparity", t.disparity_s}, {"cloud", t.cloud_s}, {"dem", t.dem_s},
           {"ortho", t.ortho_s}}}});
    std::error_code ec;
    fs::rename(tmp, final_dir, ec);
    if (ec) {  // another process finished the same frame first: keep its copy
      fs::remove_all(tmp);
      if (!fs::is_regular_file(final_dir / "meta.json"))
        throw Error(final_dir.string() + ": cannot create cache folder: " + ec.message());
    }
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
}

}  // namespace

FrameProducts LoadOrCompute(const Dataset& dataset, int frame, const StereoOptions& options) {
  options.Check();
  if (!IsCached(dataset, options, frame)) {
    FrameProducts p = ComputeFrame(dataset, frame, options);
    WriteFrameCache(dataset, options, p);
    return p;
  }
  FrameProducts p = FrameHeader(dataset, frame, options);
  const fs::path dir = FrameCacheDir(dataset, options, frame);
  p.left = dataset.LoadLeft(frame);
  p.disparity = ReadExr((dir / "disparity.exr").string());
  if (p.disparity.size() != p.left.size())
    throw Error((dir / "disparity.exr").string() + ": size differs from the left image");
  p.level.frame = "L";
  p.level.frame_from_camera = p.level_from_rover * p.rover_from_camera;
  p.level.cloud =
      DisparityToCloud(p.disparity, p.camera, p.level.frame_from_camera, options.cloud);
  p.level.dem = ReadDem((dir / "dem_L").string());
  p.level.dem_orbital = ReadDem((dir / "dem_L_orbital").string());
  p.level.ortho = ReadOrtho((dir / "ortho_L").string());
  p.level.ortho_orbital = ReadOrtho((dir / "ortho_L_orbital").string());
  p.from_cache = true;
  return p;
}

GroundProducts ComputeInFrame(const FrameProducts& p, const Pose3& frame_from_rover,
                              const std::string& frame_name, const StereoOptions& options) {
  const Pose3 frame_from_camera = frame_from_rover * p.rover_from_camera;
  const Eigen::Vector2d center =
      GridCenter(frame_from_camera, frame_from_rover, options.dem.center_distance_m);
  return ComputeGround(p.disparity, p.left, p.camera, frame_from_camera, center, frame_name,
                       options);
}

namespace {

// A frame's temporary folder `.tmp.<frame>.<pid>.<thread>` outlives its
// writer only when the writer was killed; the folders of processes still
// alive are another run's work in progress and stay.
void RemoveDeadWritersFolders(const std::string& root) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return;
  for (const auto& entry : fs::directory_iterator(root, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(".tmp.", 0) != 0) continue;
    const size_t a = name.find('.', 5);
    if (a == std::string::npos) continue;
    const size_t b = name.find('.', a + 1);
    const std::string pid_text = name.substr(a + 1, b == std::string::npos ? std::string::npos : b - a - 1);
    if (pid_text.empty() || pid_text.find_first_not_of("0123456789") != std::string::npos) continue;
    const long pid = std::strtol(pid_text.c_str(), nullptr, 10);
    if (pid == ::getpid() || pid <= 0) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    fs::remove_all(entry.path(), ec);
  }
}

}  // namespace

int ComputeDataset(const Dataset& dataset, int first, int last, const StereoOptions& options,
                   int threads, bool progress) {
  options.Check();
  RemoveDeadWritersFolders(CacheDir(dataset, options));
  if (first < 0 || last > dataset.frame_count() || first > last)
    throw Error(dataset.dir() + ": frames " + std::to_string(first) + ":" + std::to_string(last) +
                " not within 0:" + std::to_string(dataset.frame_count()));
  std::vector<int> todo;
  for (int f = first; f < last; ++f)
    if (!IsCached(dataset, options, f)) todo.push_back(f);
  Progress bar("stereo " + dataset.name() + " [" + options.Key() + "]", todo.size(), progress);
  ParallelFor(todo.size(), threads, [&](size_t i) {
    LoadOrCompute(dataset, todo[i], options);
    bar.Tick();
  });
  bar.Finish();
  return static_cast<int>(todo.size());
}

}  // namespace alper::stereo
