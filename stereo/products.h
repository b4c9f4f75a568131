#pragma once

#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/stereo/cloud.h"
#include "alper/stereo/dem.h"
#include "alper/stereo/options.h"
#include "alper/stereo/ortho.h"

namespace alper::stereo {

// Wall-clock seconds per stage.
struct StereoTimings {
  double disparity_s = 0, cloud_s = 0, dem_s = 0, ortho_s = 0;
  double total_s() const { return disparity_s + cloud_s + dem_s + ortho_s; }
};

// The products of one rectified pair in one frame F ("L", "R" or "W").
struct GroundProducts {
  std::string frame;
  Pose3 frame_from_camera;  // left camera (OpenCV) in F
  PointCloud cloud;         // in F, within the σZ range bound
  LocalDem dem;             // DemOptions::cell_m (default 5 cm)
  LocalDem dem_orbital;     // OrthoOptions::orbital_resolution_m (default 0.25 m), same extent
  Orthoimage ortho;         // on dem's grid
  Orthoimage ortho_orbital; // on dem_orbital's grid (block mean of `ortho`)
};

// Cloud, DEMs and orthoimages of a disparity map in F. The grid is centred
// at `grid_center` (F's xy, see GridCenter) and snapped to the orbital
// resolution.
GroundProducts ComputeGround(const cv::Mat1f& disparity, const cv::Mat1b& left,
                             const CameraModel& camera, const Pose3& frame_from_camera,
                             const Eigen::Vector2d& grid_center, const std::string& frame,
                             const StereoOptions& options, StereoTimings* timings = nullptr);

// The level rover frame L of docs/architecture.md: the rotation that removes
// the rover's roll and pitch and keeps its heading along +x; no translation.
// Only the attitude of `world_from_rover` is used (its yaw cancels out).
Pose3 LevelFromRover(const Pose3& world_from_rover);

// Stereo products of one dataset frame.
struct FrameProducts {
  int frame = -1;
  std::string key;            // StereoOptions::Key()
  CameraModel camera;         // the dataset's rectified camera
  Pose3 rover_from_camera;    // the frame's PTU setting
  Pose3 level_from_rover;     // IMU attitude: ground-truth roll and pitch of poses.csv
  cv::Mat1b left;             // the left image
  cv::Mat1f disparity;        // px, left image geometry, NaN = invalid
  GroundProducts level;       // everything in L: the localisers' input
  bool from_cache = false;
  StereoTimings timings;      // of the computation (zero when loaded)
};

// Computes the products of `frame` (nothing is read from or written to the cache).
FrameProducts ComputeFrame(const Dataset& dataset, int frame, const StereoOptions& options);

// The cached products of `frame` under CacheDir(), computed and written
// first when missing. A frame's folder appears whole (written aside, then
// renamed). The cloud is not stored: it is re-triangulated from the cached
// disparity (a few ms).
FrameProducts LoadOrCompute(const Dataset& dataset, int frame, const StereoOptions& options);

// The products of a frame in another frame F given frame_from_rover: the
// world frame W with a (true or estimated) world_from_rover, or the rover
// frame R with the identity. Not cached.
GroundProducts ComputeInFrame(const FrameProducts& products, const Pose3& frame_from_rover,
                              const std::string& frame_name, const StereoOptions& options);
inline GroundProducts ComputeWorld(const FrameProducts& products, const Pose3& world_from_rover,
                                   const StereoOptions& options) {
  return ComputeInFrame(products, world_from_rover, "W", options);
}

// DIR/derived/stereo/<key>-<inputs> (options key, Dataset::InputsKey), and
// the folder of one frame in it.
std::string CacheDir(const Dataset& dataset, const StereoOptions& options);
std::string FrameCacheDir(const Dataset& dataset, const StereoOptions& options, int frame);
bool IsCached(const Dataset& dataset, const StereoOptions& options, int frame);

// Writes the cached products of frames [first, last) that are missing, on
// `threads` threads (0 = all cores), with a progress bar on stderr.
// Returns the number of frames computed (the others were cached).
int ComputeDataset(const Dataset& dataset, int first, int last, const StereoOptions& options,
                   int threads = 0, bool progress = true);

}  // namespace alper::stereo
