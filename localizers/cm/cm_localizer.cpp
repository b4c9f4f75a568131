#include "alper/localizers/cm/cm_localizer.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/core/json_io.h"
#include "alper/core/parallel.h"
#include "alper/core/progress.h"
#include "alper/core/sha256.h"
#include "alper/localizers/cm/cm_options_io.h"
#include "alper/stereo/dem.h"
#include "alper/stereo/products.h"

namespace alper::cm {

using Clock = std::chrono::steady_clock;
static double MsSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

void CmOptions::Check() const {
  extraction.Check();
  network.Check();
  matching.Check();
  operator_picks.Check();
  detector.Check();
  if (orbital_source == OrbitalSource::kLandmarkFile && landmark_file.empty())
    throw Error("CmOptions: orbital_source is the landmark file but landmark_file is empty");
  if (min_new_landmarks < 1) throw Error("CmOptions: min_new_landmarks must be >= 1");
  if (min_new_landmarks_after_estimate < 1) throw Error("CmOptions: min_new_landmarks_after_estimate must be >= 1");
  if (network.min_observations < 1) throw Error("CmOptions: network.min_observations must be >= 1");
}

// -- one run --------------------------------------------------------------------

CmLocalizer::CmLocalizer(std::shared_ptr<const FrameCandidates> candidates,
                         std::shared_ptr<const OrbitalNetwork> orbital, const CmOptions& options)
    : candidates_(std::move(candidates)), orbital_(std::move(orbital)), options_(options), network_(options.network) {
  options_.Check();
  if (!orbital_) orbital_ = std::make_shared<OrbitalNetwork>();
}

loc::LocalizerEstimate CmLocalizer::Process(const loc::LocalizerInput& input) {
  static const std::vector<RockCandidate> kNone;
  const std::vector<RockCandidate>* c = &kNone;
  if (candidates_ && input.frame >= 0 && input.frame < static_cast<int>(candidates_->size()))
    c = &(*candidates_)[input.frame];
  report_ = CmCycleReport();
  return ProcessCandidates(input, *c);
}

loc::LocalizerEstimate CmLocalizer::ProcessDem(const loc::LocalizerInput& input, const Raster& dem) {
  const auto t0 = Clock::now();
  RockExtractionReport er;
  const std::vector<RockCandidate> c = ExtractRocks(dem, options_.extraction, &er);
  const double ems = MsSince(t0);
  loc::LocalizerEstimate e = ProcessCandidates(input, c);
  report_.extraction = er;
  report_.extraction_ms = ems;
  report_.total_ms += ems;
  return e;
}

loc::LocalizerEstimate CmLocalizer::ProcessCandidates(const loc::LocalizerInput& input,
                                                      const std::vector<RockCandidate>& candidates) {
  const auto t0 = Clock::now();
  report_ = CmCycleReport();
  loc::LocalizerEstimate est;
  est.frame = input.frame;
  if (!input.covariance.allFinite() || !std::isfinite(input.world_from_rover.x) ||
      !std::isfinite(input.world_from_rover.y) || !std::isfinite(input.world_from_rover.yaw)) {
    est.reason = "invalid input: non-finite pose or covariance";
    return est;
  }
  network_.Update(input, candidates, &report_.network);
  report_.network_ms = MsSince(t0);

  const int confirmed = network_.NumConfirmed();
  const int fresh = network_.NumNewConfirmed();
  const int needed = estimated_once_ ? options_.min_new_landmarks_after_estimate : options_.min_new_landmarks;
  const auto t1 = Clock::now();
  if (confirmed < options_.matching.MinLandmarks()) {
    est.reason = "too few landmarks: " + std::to_string(confirmed) + " < " +
                 std::to_string(options_.matching.MinLandmarks());
  } else if (!force_ && fresh < needed) {
    est.reason = "waiting for new landmarks: " + std::to_string(fresh) + " new < " + std::to_string(needed);
    if (!last_refusal_.empty()) est.reason += " (last attempt: " + last_refusal_ + ")";
  } else {
    force_ = false;
    report_.attempted = true;
    const LocalConstellation lc = network_.Constellation();
    const bool ok = MatchConstellation(lc, *orbital_, &index_, input.covariance, options_.matching, &report_.matching,
                                      &memory_);
    network_.MarkUsed();
    if (ok) {
      estimated_once_ = true;
      last_refusal_.clear();
      est.estimated = true;
      est.world_from_rover = report_.matching.world_from_rover;
      est.covariance = report_.matching.covariance;
      est.inliers = report_.matching.inliers;
      est.score = report_.matching.best_score;
    } else {
      ++failed_attempts_;
      last_refusal_ = report_.matching.message;
      est.reason = report_.matching.message;
      est.score = report_.matching.best_score;
    }
  }
  report_.estimation_ms = report_.attempted ? MsSince(t1) : 0.0;
  report_.total_ms = MsSince(t0);
  return est;
}

// -- factory -----------------------------------------------------------------------

CmFactory::CmFactory(std::shared_ptr<const FrameCandidates> candidates, std::vector<Rock> catalogue,
                     Georef ortho_georef, std::shared_ptr<const OrbitalNetwork> fixed_orbital,
                     const CmOptions& options)
    : candidates_(std::move(candidates)),
      catalogue_(std::move(catalogue)),
      ortho_georef_(ortho_georef),
      fixed_orbital_(std::move(fixed_orbital)),
      options_(options) {
  options_.Check();
  if (!candidates_) throw Error("CmFactory: candidates must not be null");
  if (options_.orbital_source == OrbitalSource::kSimulatedOperator) ortho_georef_.Validate("orthoimage");
  else if (!fixed_orbital_) throw Error("CmFactory: a fixed orbital network is required for this orbital source");
}

std::shared_ptr<const OrbitalNetwork> CmFactory::OrbitalForRun(Rng& rng) const {
  if (options_.orbital_source != OrbitalSource::kSimulatedOperator) return fixed_orbital_;
  return std::make_shared<OrbitalNetwork>(
      SimulateOperatorPicks(catalogue_, ortho_georef_, options_.operator_picks, rng));
}

std::unique_ptr<loc::Localizer> CmFactory::NewRun(int /*first_frame*/, Rng& rng) const {
  return std::make_unique<CmLocalizer>(candidates_, OrbitalForRun(rng), options_);
}

// -- candidates cache ------------------------------------------------------------

void WriteCandidates(const std::string& path, const FrameCandidates& fc) {
  std::ostringstream s;
  s << "frame,x,y,diameter_m,height_m,area_m2,elongation,range_m,sigma_m,noise_sigma_m\n";
  for (size_t f = 0; f < fc.size(); ++f)
    for (const auto& c : fc[f])
      s << f << ',' << CsvWriter::Format(c.point_in_level.x()) << ',' << CsvWriter::Format(c.point_in_level.y())
        << ',' << CsvWriter::Format(c.diameter_m) << ',' << CsvWriter::Format(c.height_m) << ','
        << CsvWriter::Format(c.area_m2) << ',' << CsvWriter::Format(c.elongation) << ','
        << CsvWriter::Format(c.range_m) << ',' << CsvWriter::Format(c.sigma_m) << ','
        << CsvWriter::Format(c.noise_sigma_m) << '\n';
  WriteFileAtomic(path, s.str());
}

FrameCandidates ReadCandidates(const std::string& path, int frame_count) {
  const CsvTable t = CsvTable::Read(path);
  t.RequireColumns({"frame", "x", "y", "diameter_m", "height_m", "area_m2", "elongation", "range_m", "sigma_m",
                    "noise_sigma_m"});
  FrameCandidates fc(frame_count);
  for (size_t r = 0; r < t.num_rows(); ++r) {
    const long long f = t.GetInt(r, 0);
    if (f < 0 || f >= frame_count)
      throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": frame " + std::to_string(f) + " outside 0.." +
                  std::to_string(frame_count - 1));
    RockCandidate c;
    c.point_in_level = {t.GetDouble(r, 1), t.GetDouble(r, 2)};
    c.diameter_m = t.GetDouble(r, 3);
    c.height_m = t.GetDouble(r, 4);
    c.area_m2 = t.GetDouble(r, 5);
    c.elongation = t.GetDouble(r, 6);
    c.range_m = t.GetDouble(r, 7);
    c.sigma_m = t.GetDouble(r, 8);
    c.noise_sigma_m = t.GetDouble(r, 9);
    if (!c.point_in_level.allFinite() || !(c.sigma_m > 0))
      throw Error(path + ":" + std::to_string(t.LineOf(r)) + ": non-finite position or sigma_m <= 0");
    fc[f].push_back(c);
  }
  return fc;
}

std::shared_ptr<const FrameCandidates> LoadOrExtractCandidates(const Dataset& ds, const DemProvider& dems,
                                                               const std::string& dem_key,
                                                               const RockExtractionOptions& options,
                                                               bool show_progress) {
  options.Check();
  // version: of the extraction's code (2: the opening no longer shifts the
  // mask by a pixel), so that candidates extracted before are not reused.
  const nlohmann::json key_json = {
      {"dem", dem_key}, {"extraction", ToJson(options)}, {"inputs", ds.InputsKey()}, {"version", 2}};
  const std::string key = Sha256(key_json.dump()).substr(0, 16);
  const std::string dir = ds.DerivedDir("cm/" + key);
  const std::string path = dir + "/candidates.csv";
  if (std::filesystem::exists(path)) return std::make_shared<FrameCandidates>(ReadCandidates(path, ds.frame_count()));
  auto fc = std::make_shared<FrameCandidates>(ds.frame_count());
  // Frames are independent (a DEM provider computes a missing stereo frame
  // into its own cache folder): on all cores.
  Progress progress("cm rock extraction " + ds.name(), ds.frame_count(), show_progress);
  ParallelFor(ds.frame_count(), 0, [&](size_t f) {
    (*fc)[f] = ExtractRocks(dems(static_cast<int>(f)), options);
    progress.Tick();
  });
  progress.Finish();
  SaveJsonFileAtomic(dir + "/key.json", key_json);
  WriteCandidates(path, *fc);
  return fc;
}

Raster DemFromDepth(const Dataset& ds, int frame, double res, double max_range) {
  if (!(res > 0) || !(max_range > 0)) throw Error("DemFromDepth: resolution_m and max_range_m must be > 0");
  const cv::Mat1f depth = ds.LoadDepth(frame);
  const CameraModel& cam = ds.calib().camera;
  const Pose3& w_from_r = ds.poses()[frame].world_from_rover;
  const Pose3 w_from_c = ds.WorldFromCamera(frame, w_from_r);
  const Pose3 w_from_l(QuaternionFromRpy(0, 0, w_from_r.Yaw()), w_from_r.translation);
  const Pose3 l_from_c = w_from_l.Inverse() * w_from_c;
  const int w = static_cast<int>(std::lround(max_range / res)), h = static_cast<int>(std::lround(2 * max_range / res));
  Raster dem(Georef{0.0, max_range, res, w, h}, std::numeric_limits<float>::quiet_NaN());
  cv::Mat1f sum(h, w, 0.f);
  cv::Mat1i count(h, w, 0);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const float z = depth(v, u);
      if (!std::isfinite(z) || z <= 0) continue;
      const Eigen::Vector3d p = l_from_c * cam.Unproject(u, v, z);
      const int c = static_cast<int>(std::floor(p.x() / res));
      const int r = static_cast<int>(std::floor((max_range - p.y()) / res));
      if (c < 0 || c >= w || r < 0 || r >= h) continue;
      sum(r, c) += static_cast<float>(p.z());
      ++count(r, c);
    }
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (count(r, c) > 0) dem.data(r, c) = sum(r, c) / count(r, c);
  return dem;
}

CmOptions WithDatasetDefaults(const Dataset& ds, const CmOptions& options) {
  CmOptions o = options;
  if (o.extraction.sensor_in_level.isZero() && !ds.calib().ptu.empty())
    o.extraction.sensor_in_level = ds.calib().ptu[0].rover_from_camera.translation.head<2>();
  o.Check();
  return o;
}

Raster StereoDem(const Dataset& ds, const stereo::StereoOptions& so, int f) {
  if (!stereo::IsCached(ds, so, f)) stereo::LoadOrCompute(ds, f, so);
  stereo::LocalDem dem = stereo::ReadDem(stereo::FrameCacheDir(ds, so, f) + "/dem_L");
  if (dem.frame != "L")
    throw Error(stereo::FrameCacheDir(ds, so, f) + "/dem_L: DEM in frame " + dem.frame + ", expected L");
  Raster r = dem.Height();
  r.data = r.data.clone();
  // Hole-filled cells are interpolated, not measured: no-data for CM.
  if (!dem.filled.empty()) r.data.setTo(std::numeric_limits<float>::quiet_NaN(), dem.filled);
  return r;
}

std::unique_ptr<loc::LocalizerFactory> MakeCmFactory(const Dataset& ds, const CmOptions& options,
                                                     const DemProvider& dems, const std::string& dem_key) {
  const CmOptions o = WithDatasetDefaults(ds, options);
  auto candidates = LoadOrExtractCandidates(ds, dems, dem_key, o.extraction);
  std::shared_ptr<const OrbitalNetwork> fixed;
  if (o.orbital_source == OrbitalSource::kLandmarkFile) {
    fixed = std::make_shared<OrbitalNetwork>(loc::ReadLandmarks(o.landmark_file));
  } else if (o.orbital_source == OrbitalSource::kDetector) {
    std::vector<loc::OrbitalLandmark> lms;
    for (const auto& d : DetectOrbitalRocks(ds.LoadOrtho(), ds.ortho_info(), o.detector)) lms.push_back(d.landmark);
    fixed = std::make_shared<OrbitalNetwork>(std::move(lms));
  }
  return std::make_unique<CmFactory>(candidates, ds.rocks(), ds.ortho_info().georef, fixed, o);
}

std::unique_ptr<loc::LocalizerFactory> MakeCmFactory(const Dataset& ds, const CmOptions& options) {
  options.Check();
  if (options.dem_source == DemSource::kDepth)
    return MakeCmFactory(
        ds, options, [&ds](int f) { return DemFromDepth(ds, f); }, "depth-gt/res0.05/range12");
  const stereo::StereoOptions so = options.stereo;
  so.Check();
  return MakeCmFactory(
      ds, options, [&ds, so](int f) { return StereoDem(ds, so, f); }, "stereo/" + so.Key());
}

}  // namespace alper::cm
