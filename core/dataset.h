#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "alper/core/pose.h"
#include "alper/core/raster.h"

namespace alper {

// The dataset contract of docs/dataset-format.md, implemented once. Every
// reader throws alper::Error naming the file (and line or key) on bad input.

constexpr int kDatasetFormatVersion = 1;

struct CameraModel {
  int width = 0, height = 0;       // px
  double fx = 0, fy = 0;           // px
  double cx = 0, cy = 0;           // px, pixel centres on integers
  double baseline_m = 0;           // left to right optical centre
  bool rectified = true;

  Eigen::Matrix3d K() const;
  // Pixel of a point in the left camera frame (OpenCV), z > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_camera) const;
  // Point in the left camera frame at planar depth z for pixel (u, v).
  Eigen::Vector3d Unproject(double u, double v, double z) const;
};

struct PtuSetting {
  double pan_deg = 0, tilt_deg = 0;
  Pose3 rover_from_camera;  // left camera, OpenCV frame
};

struct Calibration {
  CameraModel camera;
  std::vector<PtuSetting> ptu;
  // The setting with this pan/tilt (within 1e-6 deg), or nullptr.
  const PtuSetting* Find(double pan_deg, double tilt_deg) const;
};

struct FramePose {
  int frame = 0;
  double t = 0;  // s
  Pose3 world_from_rover;
  double pan_deg = 0, tilt_deg = 0;
};

struct Rock {
  long long id = 0;
  double x = 0, y = 0, z = 0;  // m, world
  double diameter_m = 0, height_m = 0;
};

struct SunAngles {
  double elevation_deg = 45;
  double azimuth_deg = 0;  // clockwise from north
  // Unit vector towards the sun in the world frame.
  Eigen::Vector3d DirectionToSun() const;
};

struct OrthoInfo {
  Georef georef;
  SunAngles sun;
  double gsd_blur_px = 0;
  double noise_sigma_dn = 0;
};

Calibration ReadCalibration(const std::string& path);
void WriteCalibration(const std::string& path, const Calibration& calib);
std::vector<FramePose> ReadPoses(const std::string& path);
void WritePoses(const std::string& path, const std::vector<FramePose>& poses);
std::vector<Rock> ReadRocks(const std::string& path);
void WriteRocks(const std::string& path, const std::vector<Rock>& rocks);
OrthoInfo ReadOrthoInfo(const std::string& path);
void WriteOrthoInfo(const std::string& path, const OrthoInfo& info);
Georef ReadGeorefFile(const std::string& path);
void WriteGeorefFile(const std::string& path, const Georef& georef);

// Relative paths inside a dataset.
struct DatasetPaths {
  static std::string Manifest() { return "manifest.json"; }
  static std::string Ortho() { return "orbital/ortho.png"; }
  static std::string OrthoInfo() { return "orbital/ortho.json"; }
  static std::string Dtm() { return "orbital/dtm.exr"; }
  static std::string DtmInfo() { return "orbital/dtm.json"; }
  static std::string Rocks() { return "orbital/rocks.csv"; }
  static std::string Calib() { return "rover/calib.json"; }
  static std::string Poses() { return "rover/poses.csv"; }
  static std::string Odometry() { return "rover/odometry.csv"; }
  static std::string FrameDir(int frame);  // rover/frames/NNNNNN
  static std::string Left(int frame) { return FrameDir(frame) + "/left.png"; }
  static std::string Right(int frame) { return FrameDir(frame) + "/right.png"; }
  static std::string Depth(int frame) { return FrameDir(frame) + "/depth.exr"; }
};

// A complete dataset, opened for reading. Open() parses the manifest, the
// sidecars and the CSVs; images are read on demand.
class Dataset {
 public:
  static Dataset Open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const std::string& name() const { return name_; }
  const nlohmann::json& manifest() const { return manifest_; }
  int frame_count() const { return static_cast<int>(poses_.size()); }
  const Calibration& calib() const { return calib_; }
  const std::vector<FramePose>& poses() const { return poses_; }
  const std::vector<FramePose>& odometry() const { return odometry_; }
  const std::vector<Rock>& rocks() const { return rocks_; }
  const OrthoInfo& ortho_info() const { return ortho_info_; }
  const Georef& dtm_georef() const { return dtm_georef_; }
  // The PTU setting of a frame (checked to exist at Open()).
  const PtuSetting& Ptu(int frame) const;
  // world_from_camera of the left camera of a frame, from a rover pose.
  Pose3 WorldFromCamera(int frame, const Pose3& world_from_rover) const;

  std::string Path(const std::string& relative) const;
  cv::Mat1w LoadOrtho() const;
  Raster LoadDtm() const;
  cv::Mat1b LoadLeft(int frame) const;
  cv::Mat1b LoadRight(int frame) const;
  cv::Mat1f LoadDepth(int frame) const;
  // DIR/derived/<sub>, created on demand.
  std::string DerivedDir(const std::string& sub) const;
  // 12 hex digits of a digest of every input file's SHA-256 (the manifest's
  // `files`): part of every cache key, so that a cache computed from other
  // images, calibration or poses is never read for these.
  const std::string& InputsKey() const { return inputs_key_; }

 private:
  std::string dir_, name_, inputs_key_;
  nlohmann::json manifest_;
  Calibration calib_;
  std::vector<FramePose> poses_, odometry_;
  std::vector<Rock> rocks_;
  OrthoInfo ortho_info_;
  Georef dtm_georef_;
};

// Everything a dataset holds, in memory: what WriteDataset writes.
struct DatasetContent {
  std::string name;
  long long seed = 0;
  nlohmann::json scene = nlohmann::json::object();
  nlohmann::json generator = {{"version", "cpp-writer"}, {"blender", "none"}};
  nlohmann::json timings = nlohmann::json::object();
  Calibration calib;
  std::vector<FramePose> poses, odometry;
  std::vector<Rock> rocks;
  OrthoInfo ortho_info;
  cv::Mat1w ortho;
  Raster dtm;
  struct Frame {
    cv::Mat1b left, right;
    cv::Mat1f depth;
  };
  std::vector<Frame> frames;
};

// Writes a dataset; the manifest, with every checksum and "complete": true, is
// written last and atomically.
void WriteDataset(const std::string& dir, const DatasetContent& content);

// Builds manifest.json for the files already in `dir` and writes it
// atomically; used by WriteDataset.
void WriteManifest(const std::string& dir, nlohmann::json manifest, int frame_count);

struct DatasetProblem {
  std::string file;    // relative to the dataset folder
  std::string reason;
};
// Validates a dataset against the contract; an empty list means valid.
std::vector<DatasetProblem> CheckDataset(const std::string& dir);

}  // namespace alper
