#include "alper/core/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>
#include <tuple>

#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/file_util.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/core/sha256.h"

namespace fs = std::filesystem;

namespace alper {
namespace {

const std::vector<std::string> kPoseColumns = {"frame", "t",  "x",  "y",   "z",   "qw",
                                               "qx",    "qy", "qz", "pan", "tilt"};
const std::vector<std::string> kRockColumns = {"id", "x", "y", "z", "diameter_m", "height_m"};
constexpr double kPtuMatchDeg = 1e-6;
constexpr double kUnitQuaternionTolerance = 1e-6;

std::string Fmt(double v) { return CsvWriter::Format(v); }

}  // namespace

Eigen::Matrix3d CameraModel::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d CameraModel::Project(const Eigen::Vector3d& p) const {
  return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
}

Eigen::Vector3d CameraModel::Unproject(double u, double v, double z) const {
  return {(u - cx) / fx * z, (v - cy) / fy * z, z};
}

const PtuSetting* Calibration::Find(double pan_deg, double tilt_deg) const {
  for (const auto& s : ptu)
    if (std::abs(s.pan_deg - pan_deg) <= kPtuMatchDeg &&
        std::abs(s.tilt_deg - tilt_deg) <= kPtuMatchDeg)
      return &s;
  return nullptr;
}

Eigen::Vector3d SunAngles::DirectionToSun() const {
  const double el = DegToRad(elevation_deg), az = DegToRad(azimuth_deg);
  return {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};
}

std::string DatasetPaths::FrameDir(int frame) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "rover/frames/%06d", frame);
  return buf;
}

// ---------------------------------------------------------------- calib.json

Calibration ReadCalibration(const std::string& path) {
  const nlohmann::json j = LoadJsonFile(path);
  Calibration c;
  CameraModel& m = c.camera;
  m.width = JsonGet<int>(j, "width", path);
  m.height = JsonGet<int>(j, "height", path);
  m.fx = JsonGet<double>(j, "fx", path);
  m.fy = JsonGet<double>(j, "fy", path);
  m.cx = JsonGet<double>(j, "cx", path);
  m.cy = JsonGet<double>(j, "cy", path);
  m.baseline_m = JsonGet<double>(j, "baseline_m", path);
  m.rectified = JsonGet<bool>(j, "rectified", path);
  if (m.width <= 0 || m.height <= 0) throw Error(path + ": width and height must be positive");
  if (!(m.fx > 0) || !(m.fy > 0)) throw Error(path + ": fx and fy must be positive");
  if (!(m.baseline_m > 0)) throw Error(path + ": key 'baseline_m' must be positive");
  // Stereo reads the pairs as rectified; an unrectified pair would be
  // matched along the wrong lines.
  if (!m.rectified) throw Error(path + ": key 'rectified' is false; the stereo pipeline needs rectified pairs");
  const nlohmann::json* ptu = JsonFind(j, "ptu");
  if (ptu == nullptr || !ptu->is_array() || ptu->empty())
    throw Error(path + ": key 'ptu' must be a non-empty array of PTU settings");
  for (size_t i = 0; i < ptu->size(); ++i) {
    const std::string where = path + ": ptu[" + std::to_string(i) + "]";
    const nlohmann::json& e = (*ptu)[i];
    PtuSetting s;
    s.pan_deg = JsonGet<double>(e, "pan_deg", where);
    s.tilt_deg = JsonGet<double>(e, "tilt_deg", where);
    const nlohmann::json* mat = JsonFind(e, "rover_from_camera");
    if (mat == nullptr || !mat->is_array() || mat->size() != 4)
      throw Error(where + ": key 'rover_from_camera' must be a 4x4 array of rows");
    Eigen::Matrix4d t;
    for (int r = 0; r < 4; ++r) {
      const auto& row = (*mat)[r];
      if (!row.is_array() || row.size() != 4)
        throw Error(where + ": rover_from_camera row " + std::to_string(r) + " must hold 4 numbers");
      for (int col = 0; col < 4; ++col) {
        if (!row[col].is_number())
          throw Error(where + ": rover_from_camera[" + std::to_string(r) + "][" +
                      std::to_string(col) + "] must be a number");
        t(r, col) = row[col].get<double>();
      }
    }
    const Eigen::Matrix3d rot = t.topLeftCorner<3, 3>();
    if ((rot * rot.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        std::abs(rot.determinant() - 1) > 1e-6)
      throw Error(where + ": rover_from_camera is not a rigid transform (rotation not orthonormal)");
    s.rover_from_camera = Pose3::FromMatrix(t);
    c.ptu.push_back(s);
  }
  return c;
}

void WriteCalibration(const std::string& path, const Calibration& c) {
  const CameraModel& m = c.camera;
  nlohmann::json j = {{"width", m.width}, {"height", m.height}, {"fx", m.fx},
                      {"fy", m.fy},       {"cx", m.cx},         {"cy", m.cy},
                      {"baseline_m", m.baseline_m}, {"rectified", m.rectified}};
  j["ptu"] = nlohmann::json::array();
  for (const auto& s : c.ptu) {
    const Eigen::Matrix4d t = s.rover_from_camera.Matrix();
    nlohmann::json rows = nlohmann::json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({t(r, 0), t(r, 1), t(r, 2), t(r, 3)});
    j["ptu"].push_back({{"pan_deg", s.pan_deg}, {"tilt_deg", s.tilt_deg}, {"rover_from_camera", rows}});
  }
  SaveJsonFileAtomic(path, j);
}

// ------------------------------------------------------------------ poses.csv

namespace {

// A world coordinate within the georef's physical range.
void RequireCoordinate(double v, const std::string& path, size_t line, const std::string& column) {
  if (!(std::abs(v) <= Georef::kMaxCoordinateM))
    throw Error(path + ":" + std::to_string(line) + ": column '" + column + "' = " + Fmt(v) +
                ", expected within +-1e7 m");
}

}  // namespace

std::vector<FramePose> ReadPoses(const std::string& path) {
  const CsvTable t = CsvTable::Read(path);
  t.RequireColumns(kPoseColumns);
  std::vector<FramePose> poses;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    FramePose p;
    const long long frame = t.GetInt(r, 0);  // compared whole: 4294967296 is no frame 0
    if (frame != static_cast<long long>(r))
      throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": frame " + std::to_string(frame) +
                  ", expected " + std::to_string(r) + " (frames 0..N-1 in order)");
    p.frame = static_cast<int>(frame);
    double v[10];
    for (int c = 1; c <= 10; ++c) {
      v[c - 1] = t.GetDouble(r, c);
      if (!std::isfinite(v[c - 1]))
        throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": column '" + kPoseColumns[c] +
                    "' must be finite");
    }
    for (int c = 2; c <= 4; ++c) RequireCoordinate(v[c - 1], path, t.LineOf(r), kPoseColumns[c]);
    p.t = v[0];
    const Eigen::Quaterniond q(v[4], v[5], v[6], v[7]);
    if (std::abs(q.norm() - 1.0) > kUnitQuaternionTolerance)
      throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": quaternion norm " + Fmt(q.norm()) +
                  ", expected 1 (within 1e-6)");
    p.world_from_rover = Pose3(q, Eigen::Vector3d(v[1], v[2], v[3]));
    p.pan_deg = v[8];
    p.tilt_deg = v[9];
    poses.push_back(p);
  }
  return poses;
}

void WritePoses(const std::string& path, const std::vector<FramePose>& poses) {
  std::string text;
  for (size_t i = 0; i < kPoseColumns.size(); ++i) text += (i ? "," : "") + kPoseColumns[i];
  text += "\n";
  for (const auto& p : poses) {
    Eigen::Quaterniond q = p.world_from_rover.rotation;
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    const auto& tr = p.world_from_rover.translation;
    text += std::to_string(p.frame) + "," + Fmt(p.t) + "," + Fmt(tr.x()) + "," + Fmt(tr.y()) +
            "," + Fmt(tr.z()) + "," + Fmt(q.w()) + "," + Fmt(q.x()) + "," + Fmt(q.y()) + "," +
            Fmt(q.z()) + "," + Fmt(p.pan_deg) + "," + Fmt(p.tilt_deg) + "\n";
  }
  WriteFileAtomic(path, text);
}

// ------------------------------------------------------------------ rocks.csv

std::vector<Rock> ReadRocks(const std::string& path) {
  const CsvTable t = CsvTable::Read(path);
  t.RequireColumns(kRockColumns);
  std::vector<Rock> rocks;
  std::set<long long> ids;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    Rock k;
    k.id = t.GetInt(r, 0);
    if (!ids.insert(k.id).second)
      throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": duplicate rock id " +
                  std::to_string(k.id));
    double* fields[] = {&k.x, &k.y, &k.z, &k.diameter_m, &k.height_m};
    for (int c = 1; c <= 5; ++c) {
      *fields[c - 1] = t.GetDouble(r, c);
      if (!std::isfinite(*fields[c - 1]))
        throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": column '" + kRockColumns[c] +
                    "' must be finite");
    }
    for (int c = 1; c <= 3; ++c) RequireCoordinate(*fields[c - 1], path, t.LineOf(r), kRockColumns[c]);
    if (!(k.diameter_m > 0))
      throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": diameter_m must be positive");
    rocks.push_back(k);
  }
  return rocks;
}

void WriteRocks(const std::string& path, const std::vector<Rock>& rocks) {
  std::string text = "id,x,y,z,diameter_m,height_m\n";
  for (const auto& k : rocks)
    text += std::to_string(k.id) + "," + Fmt(k.x) + "," + Fmt(k.y) + "," + Fmt(k.z) + "," +
            Fmt(k.diameter_m) + "," + Fmt(k.height_m) + "\n";
  WriteFileAtomic(path, text);
}

// ------------------------------------------------------------------ sidecars

OrthoInfo ReadOrthoInfo(const std::string& path) {
  const nlohmann::json j = LoadJsonFile(path);
  OrthoInfo o;
  o.georef = GeorefFromJson(j, path);
  o.sun.elevation_deg = JsonGet<double>(j, "sun.elevation_deg", path);
  o.sun.azimuth_deg = JsonGet<double>(j, "sun.azimuth_deg", path);
  if (o.sun.elevation_deg < 0 || o.sun.elevation_deg > 90)
    throw Error(path + ": key 'sun.elevation_deg' must be in [0, 90], got " +
                Fmt(o.sun.elevation_deg));
  if (o.sun.azimuth_deg < 0 || o.sun.azimuth_deg >= 360)
    throw Error(path + ": key 'sun.azimuth_deg' must be in [0, 360), got " +
                Fmt(o.sun.azimuth_deg));
  o.gsd_blur_px = JsonGetOr<double>(j, "gsd_blur_px", path, 0.0);
  o.noise_sigma_dn = JsonGetOr<double>(j, "noise_sigma_dn", path, 0.0);
  if (!(o.gsd_blur_px >= 0) || !std::isfinite(o.gsd_blur_px))
    throw Error(path + ": key 'gsd_blur_px' must be a finite number >= 0, got " + Fmt(o.gsd_blur_px));
  if (!(o.noise_sigma_dn >= 0) || !std::isfinite(o.noise_sigma_dn))
    throw Error(path + ": key 'noise_sigma_dn' must be a finite number >= 0, got " + Fmt(o.noise_sigma_dn));
  return o;
}

void WriteOrthoInfo(const std::string& path, const OrthoInfo& o) {
  nlohmann::json j = GeorefToJson(o.georef);
  j["sun"] = {{"elevation_deg", o.sun.elevation_deg}, {"azimuth_deg", o.sun.azimuth_deg}};
  j["gsd_blur_px"] = o.gsd_blur_px;
  j["noise_sigma_dn"] = o.noise_sigma_dn;
  SaveJsonFileAtomic(path, j);
}

Georef ReadGeorefFile(const std::string& path) { return GeorefFromJson(LoadJsonFile(path), path); }

void WriteGeorefFile(const std::string& path, const Georef& g) {
  SaveJsonFileAtomic(path, GeorefToJson(g));
}

// ------------------------------------------------------------------ manifest

namespace {

struct ManifestInfo {
  std::string name;
  int frame_count = 0;
};

// A traverse of 300 km at 0.3 m steps: beyond it a manifest is not a rover's.
constexpr int kMaxFrames = 1000000;

ManifestInfo ParseManifest(const nlohmann::json& m, const std::string& path) {
  const std::string format = JsonGet<std::string>(m, "format", path);
  if (format != "alper-dataset")
    throw Error(path + ": key 'format' must be \"alper-dataset\", got \"" + format + "\"");
  const int version = JsonGet<int>(m, "format_version", path);
  if (version != kDatasetFormatVersion)
    throw Error(path + ": format_version " + std::to_string(version) + " is not supported (this " +
                "build reads version " + std::to_string(kDatasetFormatVersion) + ")");
  ManifestInfo info;
  info.name = JsonGet<std::string>(m, "name", path);
  JsonGet<long long>(m, "seed", path);
  if (!JsonFind(m, "scene") || !JsonFind(m, "scene")->is_object())
    throw Error(path + ": key 'scene' must be an object");
  JsonGet<std::string>(m, "generator.version", path);
  JsonGet<std::string>(m, "generator.blender", path);
  info.frame_count = JsonGet<int>(m, "frame_count", path);
  if (info.frame_count < 0 || info.frame_count > kMaxFrames)
    throw Error(path + ": key 'frame_count' must be in [0, " + std::to_string(kMaxFrames) + "], got " +
                std::to_string(info.frame_count));
  if (!JsonFind(m, "files") || !JsonFind(m, "files")->is_object())
    throw Error(path + ": key 'files' must be an object");
  if (!JsonFind(m, "timings") || !JsonFind(m, "timings")->is_object())
    throw Error(path + ": key 'timings' must be an object");
  if (!JsonGet<bool>(m, "complete", path))
    throw Error(path + ": the dataset is not complete (generation unfinished or interrupted)");
  return info;
}

}  // namespace

// -------------------------------------------------------------------- Dataset

Dataset Dataset::Open(const std::string& dir) {
  Dataset d;
  d.dir_ = dir;
  if (!fs::is_directory(dir)) throw Error(dir + ": dataset folder not found");
  const std::string manifest_path = d.Path(DatasetPaths::Manifest());
  d.manifest_ = LoadJsonFile(manifest_path);
  const ManifestInfo info = ParseManifest(d.manifest_, manifest_path);
  d.name_ = info.name;
  d.inputs_key_ = Sha256(d.manifest_["files"].dump()).substr(0, 12);
  d.calib_ = ReadCalibration(d.Path(DatasetPaths::Calib()));
  d.poses_ = ReadPoses(d.Path(DatasetPaths::Poses()));
  d.odometry_ = ReadPoses(d.Path(DatasetPaths::Odometry()));
  d.rocks_ = ReadRocks(d.Path(DatasetPaths::Rocks()));
  d.ortho_info_ = ReadOrthoInfo(d.Path(DatasetPaths::OrthoInfo()));
  d.dtm_georef_ = ReadGeorefFile(d.Path(DatasetPaths::DtmInfo()));
  if (static_cast<int>(d.poses_.size()) != info.frame_count)
    throw Error(d.Path(DatasetPaths::Poses()) + ": " + std::to_string(d.poses_.size()) +
                " frames, the manifest says " + std::to_string(info.frame_count));
  if (d.odometry_.size() != d.poses_.size())
    throw Error(d.Path(DatasetPaths::Odometry()) + ": " + std::to_string(d.odometry_.size()) +
                " frames, poses.csv has " + std::to_string(d.poses_.size()));
  for (const auto* list : {&d.poses_, &d.odometry_})
    for (const auto& p : *list)
      if (!d.calib_.Find(p.pan_deg, p.tilt_deg))
        throw Error(d.Path(list == &d.poses_ ? DatasetPaths::Poses() : DatasetPaths::Odometry()) +
                    ": frame " + std::to_string(p.frame) + ": pan/tilt " + Fmt(p.pan_deg) + "/" +
                    Fmt(p.tilt_deg) + " has no entry in calib.json");
  return d;
}

std::string Dataset::Path(const std::string& relative) const {
  return (fs::path(dir_) / relative).string();
}

const PtuSetting& Dataset::Ptu(int frame) const {
  const FramePose& p = poses_.at(static_cast<size_t>(frame));
  return *calib_.Find(p.pan_deg, p.tilt_deg);
}

Pose3 Dataset::WorldFromCamera(int frame, const Pose3& world_from_rover) const {
  return world_from_rover * Ptu(frame).rover_from_camera;
}

cv::Mat1w Dataset::LoadOrtho() const {
  const std::string path = Path(DatasetPaths::Ortho());
  cv::Mat1w img = ReadPngGray16(path);
  if (img.cols != ortho_info_.georef.width || img.rows != ortho_info_.georef.height)
    throw Error(path + ": " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                " px, ortho.json says " + std::to_string(ortho_info_.georef.width) + "x" +
                std::to_string(ortho_info_.georef.height));
  return img;
}

Raster Dataset::LoadDtm() const {
  const std::string path = Path(DatasetPaths::Dtm());
  Raster r;
  r.georef = dtm_georef_;
  r.data = ReadExr(path);
  if (r.data.cols != dtm_georef_.width || r.data.rows != dtm_georef_.height)
    throw Error(path + ": " + std::to_string(r.data.cols) + "x" + std::to_string(r.data.rows) +
                " px, dtm.json says " + std::to_string(dtm_georef_.width) + "x" +
                std::to_string(dtm_georef_.height));
  return r;
}

namespace {
template <typename M>
M CheckedFrameImage(M img, const std::string& path, const CameraModel& cam) {
  if (img.cols != cam.width || img.rows != cam.height)
    throw Error(path + ": " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                " px, calib.json says " + std::to_string(cam.width) + "x" +
                std::to_string(cam.height));
  return img;
}
}  // namespace

cv::Mat1b Dataset::LoadLeft(int frame) const {
  const std::string p = Path(DatasetPaths::Left(frame));
  return CheckedFrameImage(ReadPngGray8(p), p, calib_.camera);
}
cv::Mat1b Dataset::LoadRight(int frame) const {
  const std::string p = Path(DatasetPaths::Right(frame));
  return CheckedFrameImage(ReadPngGray8(p), p, calib_.camera);
}
cv::Mat1f Dataset::LoadDepth(int frame) const {
  const std::string p = Path(DatasetPaths::Depth(frame));
  return CheckedFrameImage(ReadExr(p), p, calib_.camera);
}

std::string Dataset::DerivedDir(const std::string& sub) const {
  const fs::path p = fs::path(dir_) / "derived" / sub;
  fs::create_directories(p);
  return p.string();
}

// -------------------------------------------------------------------- writing

void WriteManifest(const std::string& dir, nlohmann::json manifest, int frame_count) {
  nlohmann::json files = nlohmann::json::object();
  std::vector<std::string> rel;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string r = fs::relative(e.path(), dir).generic_string();
    if (r == DatasetPaths::Manifest() || r.rfind("derived/", 0) == 0) continue;
    rel.push_back(r);
  }
  std::sort(rel.begin(), rel.end());
  for (const auto& r : rel) {
    const std::string p = (fs::path(dir) / r).string();
    files[r] = {{"sha256", Sha256File(p)}, {"bytes", fs::file_size(p)}};
  }
  manifest["format"] = "alper-dataset";
  manifest["format_version"] = kDatasetFormatVersion;
  manifest["frame_count"] = frame_count;
  manifest["files"] = files;
  manifest["complete"] = true;
  SaveJsonFileAtomic((fs::path(dir) / DatasetPaths::Manifest()).string(), manifest);
}

void WriteDataset(const std::string& dir, const DatasetContent& c) {
  auto path = [&](const std::string& r) { return (fs::path(dir) / r).string(); };
  fs::create_directories(dir);
  // An existing manifest would claim completeness for files about to change.
  fs::remove(path(DatasetPaths::Manifest()));
  if (c.frames.size() != c.poses.size())
    throw Error(dir + ": " + std::to_string(c.frames.size()) + " frames of images for " +
                std::to_string(c.poses.size()) + " poses");
  WritePng(path(DatasetPaths::Ortho()), c.ortho);
  WriteOrthoInfo(path(DatasetPaths::OrthoInfo()), c.ortho_info);
  WriteExr(path(DatasetPaths::Dtm()), c.dtm.data);
  WriteGeorefFile(path(DatasetPaths::DtmInfo()), c.dtm.georef);
  WriteRocks(path(DatasetPaths::Rocks()), c.rocks);
  WriteCalibration(path(DatasetPaths::Calib()), c.calib);
  WritePoses(path(DatasetPaths::Poses()), c.poses);
  WritePoses(path(DatasetPaths::Odometry()), c.odometry);
  for (size_t i = 0; i < c.frames.size(); ++i) {
    const int f = static_cast<int>(i);
    WritePng(path(DatasetPaths::Left(f)), c.frames[i].left);
    WritePng(path(DatasetPaths::Right(f)), c.frames[i].right);
    WriteExr(path(DatasetPaths::Depth(f)), c.frames[i].depth);
  }
  nlohmann::json m = {{"name", c.name},           {"seed", c.seed},
                      {"scene", c.scene},         {"generator", c.generator},
                      {"timings", c.timings}};
  WriteManifest(dir, m, static_cast<int>(c.frames.size()));
}

// ------------------------------------------------------------------- checking

std::vector<DatasetProblem> CheckDataset(const std::string& dir) {
  std::vector<DatasetProblem> problems;
  auto path = [&](const std::string& r) { return (fs::path(dir) / r).string(); };
  // Runs one check; an alper::Error becomes a problem of `rel` with the
  // absolute path prefix removed from its message.
  auto attempt = [&](const std::string& rel, const std::function<void()>& f) {
    try {
      f();
      return true;
    } catch (const std::exception& e) {
      std::string reason = e.what();
      const std::string prefix = path(rel) + ":";
      if (reason.rfind(prefix, 0) == 0) {
        reason = reason.substr(prefix.size());
        if (!reason.empty() && reason[0] == ' ') reason.erase(0, 1);
        else reason = "line " + reason;
      }
      problems.push_back({rel, reason});
      return false;
    }
  };
  if (!fs::is_directory(dir)) return {{".", "dataset folder not found"}};

  nlohmann::json manifest;
  ManifestInfo info;
  const bool manifest_ok = attempt(DatasetPaths::Manifest(), [&] {
    manifest = LoadJsonFile(path(DatasetPaths::Manifest()));
    info = ParseManifest(manifest, path(DatasetPaths::Manifest()));
  });

  // Checksums of every listed file.
  if (manifest_ok) {
    for (const auto& [rel, entry] : manifest["files"].items()) {
      attempt(rel, [&, rel = rel, entry = entry] {
        const std::string p = path(rel);
        if (!fs::is_regular_file(p)) throw Error(p + ": listed in manifest.json but missing");
        const std::string where = "manifest.json files[\"" + rel + "\"]";
        const auto bytes = JsonGet<long long>(entry, "bytes", where);
        const auto sha = JsonGet<std::string>(entry, "sha256", where);
        if (static_cast<long long>(fs::file_size(p)) != bytes)
          throw Error(p + ": " + std::to_string(fs::file_size(p)) + " bytes, manifest says " +
                      std::to_string(bytes));
        if (Sha256File(p) != sha) throw Error(p + ": SHA-256 differs from manifest.json");
      });
    }
  }

  OrthoInfo ortho;
  Georef dtm_georef;
  Calibration calib;
  std::vector<FramePose> poses, odo;
  const bool ortho_ok =
      attempt(DatasetPaths::OrthoInfo(), [&] { ortho = ReadOrthoInfo(path(DatasetPaths::OrthoInfo())); });
  const bool dtm_ok =
      attempt(DatasetPaths::DtmInfo(), [&] { dtm_georef = ReadGeorefFile(path(DatasetPaths::DtmInfo())); });
  const bool calib_ok =
      attempt(DatasetPaths::Calib(), [&] { calib = ReadCalibration(path(DatasetPaths::Calib())); });
  const bool poses_ok =
      attempt(DatasetPaths::Poses(), [&] { poses = ReadPoses(path(DatasetPaths::Poses())); });
  const bool odo_ok =
      attempt(DatasetPaths::Odometry(), [&] { odo = ReadPoses(path(DatasetPaths::Odometry())); });
  attempt(DatasetPaths::Rocks(), [&] { ReadRocks(path(DatasetPaths::Rocks())); });

  attempt(DatasetPaths::Ortho(), [&] {
    const cv::Mat1w img = ReadPngGray16(path(DatasetPaths::Ortho()));
    if (ortho_ok && (img.cols != ortho.georef.width || img.rows != ortho.georef.height))
      throw Error(path(DatasetPaths::Ortho()) + ": " + std::to_string(img.cols) + "x" +
                  std::to_string(img.rows) + " px, ortho.json says " +
                  std::to_string(ortho.georef.width) + "x" + std::to_string(ortho.georef.height));
  });
  attempt(DatasetPaths::Dtm(), [&] {
    const cv::Mat1f dtm = ReadExr(path(DatasetPaths::Dtm()));
    if (dtm_ok && (dtm.cols != dtm_georef.width || dtm.rows != dtm_georef.height))
      throw Error(path(DatasetPaths::Dtm()) + ": " + std::to_string(dtm.cols) + "x" +
                  std::to_string(dtm.rows) + " px, dtm.json says " +
                  std::to_string(dtm_georef.width) + "x" + std::to_string(dtm_georef.height));
    if (cv::checkRange(dtm, true) == false)
      throw Error(path(DatasetPaths::Dtm()) + ": contains NaN or infinite heights");
  });

  if (poses_ok && odo_ok && poses.size() != odo.size())
    problems.push_back({DatasetPaths::Odometry(), std::to_string(odo.size()) +
                                                      " frames, poses.csv has " +
                                                      std::to_string(poses.size())});
  if (manifest_ok && poses_ok && static_cast<int>(poses.size()) != info.frame_count)
    problems.push_back({DatasetPaths::Poses(), std::to_string(poses.size()) +
                                                   " frames, manifest.json says frame_count " +
                                                   std::to_string(info.frame_count)});
  if (calib_ok) {
    for (const auto& [rel, list, ok] :
         {std::tuple{DatasetPaths::Poses(), &poses, poses_ok},
          std::tuple{DatasetPaths::Odometry(), &odo, odo_ok}}) {
      if (!ok) continue;
      for (const auto& p : *list)
        if (!calib.Find(p.pan_deg, p.tilt_deg)) {
          problems.push_back({rel, "frame " + std::to_string(p.frame) + ": pan/tilt " +
                                       Fmt(p.pan_deg) + "/" + Fmt(p.tilt_deg) +
                                       " has no entry in calib.json"});
          break;
        }
    }
  }

  // Frames whose files are looked for: those both the manifest and the poses
  // know when both are readable (a mismatch is reported above), so that the
  // work is bounded by the files a dataset really has.
  const int frames = manifest_ok && poses_ok ? std::min(info.frame_count, static_cast<int>(poses.size()))
                     : manifest_ok           ? info.frame_count
                     : poses_ok              ? static_cast<int>(poses.size())
                                             : 0;
  for (int f = 0; f < frames; ++f) {
    for (const std::string& rel : {DatasetPaths::Left(f), DatasetPaths::Right(f)}) {
      attempt(rel, [&] {
        // Decoded whole, as the pipeline reads it: an RGB, 16-bit or corrupt
        // image is a problem here too, not only when a localiser reads it.
        const cv::Size s = ReadPngGray8(path(rel)).size();
        if (calib_ok && (s.width != calib.camera.width || s.height != calib.camera.height))
          throw Error(path(rel) + ": " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                      " px, calib.json says " + std::to_string(calib.camera.width) + "x" +
                      std::to_string(calib.camera.height));
      });
    }
    attempt(DatasetPaths::Depth(f), [&] {
      const std::string p = path(DatasetPaths::Depth(f));
      const cv::Mat1f depth = ReadExr(p);
      if (calib_ok && (depth.cols != calib.camera.width || depth.rows != calib.camera.height))
        throw Error(p + ": " + std::to_string(depth.cols) + "x" + std::to_string(depth.rows) +
                    " px, calib.json says " + std::to_string(calib.camera.width) + "x" +
                    std::to_string(calib.camera.height));
      for (int r = 0; r < depth.rows; ++r)
        for (int c = 0; c < depth.cols; ++c) {
          const float z = depth(r, c);
          if (!std::isnan(z) && !(z > 0 && std::isfinite(z)))
            throw Error(p + ": pixel (" + std::to_string(c) + ", " + std::to_string(r) +
                        ") has depth " + Fmt(z) + ", expected > 0 or NaN");
        }
    });
  }
  return problems;
}

}  // namespace alper
