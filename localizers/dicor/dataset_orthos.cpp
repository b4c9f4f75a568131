#include "alper/localizers/dicor/dataset_orthos.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/core/parallel.h"
#include "alper/core/progress.h"
#include "alper/core/sha256.h"
#include "alper/stereo/ortho.h"
#include "alper/stereo/products.h"

namespace alper::dicor {
namespace fs = std::filesystem;

std::string OrthoSourceOptions::Check() const {
  try {
    stereo.Check();
  } catch (const Error& e) {
    return std::string("ortho.stereo: ") + e.what();
  }
  if (min_plane_cells < 3) return "ortho.min_plane_cells must be >= 3";
  if (!(plane_outlier_m > 0)) return "ortho.plane_outlier_m must be > 0";
  if (!(max_plane_rms_m > 0)) return "ortho.max_plane_rms_m must be > 0";
  if (threads < 0) return "ortho.threads must be >= 0";
  return "";
}

std::string OrthoSourceOptions::Key() const {
  const nlohmann::json j = {{"version", kDicorOrthoVersion},
                            {"stereo", stereo.Key()},
                            {"flat_ground_fallback", flat_ground_fallback},
                            {"min_plane_cells", min_plane_cells},
                            {"plane_outlier_m", plane_outlier_m},
                            {"max_plane_rms_m", max_plane_rms_m}};
  return Sha256(j.dump()).substr(0, 12);
}

std::string DicorCacheDir(const Dataset& dataset, const OrthoSourceOptions& options) {
  return (fs::path(dataset.dir()) / "derived" / "dicor" / (options.Key() + "-" + dataset.InputsKey())).string();
}

namespace {

// Least-squares plane z = a + b x + c y of the DEM cells with a height, with
// one refit without the cells far from the first (rocks). Returns false when
// too few cells.
bool FitGroundPlane(const stereo::LocalDem& dem, const OrthoSourceOptions& o, Eigen::Vector3d* abc,
                    double* rms_m) {
  const Georef& g = dem.georef;
  Eigen::Vector3d q = Eigen::Vector3d::Zero();
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
    Eigen::Vector3d atz = Eigen::Vector3d::Zero();
    double zz = 0;
    int n = 0;
    for (int r = 0; r < g.height; ++r)
      for (int c = 0; c < g.width; ++c) {
        const float z = dem.mean(r, c);
        if (!std::isfinite(z)) continue;
        const Eigen::Vector2d p = g.PixelToWorld(c, r);
        const Eigen::Vector3d phi(1, p.x(), p.y());
        if (pass == 1 && std::abs(phi.dot(q) - z) > o.plane_outlier_m) continue;
        ata += phi * phi.transpose();
        atz += phi * z;
        zz += double(z) * z;
        ++n;
      }
    if (n < o.min_plane_cells) return false;
    q = ata.ldlt().solve(atz);
    // Residual sum of squares of the fit: z'z - q'A'z.
    *rms_m = std::sqrt(std::max(zz - q.dot(atz), 0.0) / n);
  }
  *abc = q;
  return true;
}

LocalOrtho ToLocal(const stereo::Orthoimage& o) {
  LocalOrtho l;
  l.image.georef = o.georef;
  l.image.data = o.intensity;
  l.valid = o.valid;
  return l;
}

}  // namespace

LocalOrtho MakeDatasetOrtho(const Dataset& dataset, int frame, const OrthoSourceOptions& o,
                            double* seconds) {
  if (const std::string e = o.Check(); !e.empty()) throw Error("MakeDatasetOrtho: " + e);
  const stereo::FrameProducts p = stereo::LoadOrCompute(dataset, frame, o.stereo);
  const auto t0 = std::chrono::steady_clock::now();
  LocalOrtho out;
  // The ground plane of the frame; the fallback only where the ground is a
  // plane (on hills, the plane extrapolated beyond the stereo range puts the
  // far texture in the wrong place: measured in docs/dicor.md).
  Eigen::Vector3d abc(0, 0, 0);  // z_L = 0: the ground under the rover
  double rms = 0;
  const bool fitted = FitGroundPlane(p.level.dem, o, &abc, &rms);
  if (!o.flat_ground_fallback || (fitted && rms > o.max_plane_rms_m)) {
    out = ToLocal(p.level.ortho_orbital);
  } else {
    // Fill the cells that neither the fine nor the coarse DEM covers with the
    // ground plane, then orthorectify as stereo does (visibility included).
    stereo::LocalDem dem = p.level.dem;
    dem.mean = dem.mean.clone();
    const stereo::LocalDem& coarse = p.level.dem_orbital;
    const int f = o.stereo.CoarseFactor();
    for (int r = 0; r < dem.mean.rows; ++r)
      for (int c = 0; c < dem.mean.cols; ++c) {
        if (std::isfinite(dem.mean(r, c))) continue;
        const int cr = r / f, cc = c / f;
        if (cr < coarse.mean.rows && cc < coarse.mean.cols && std::isfinite(coarse.mean(cr, cc)))
          continue;  // RenderOrtho uses the coarse height there
        const Eigen::Vector2d q = dem.georef.PixelToWorld(c, r);
        dem.mean(r, c) = static_cast<float>(abc(0) + abc(1) * q.x() + abc(2) * q.y());
      }
    const stereo::Orthoimage fine = stereo::RenderOrtho(
        dem, &coarse, p.left, p.disparity, p.camera, p.level.frame_from_camera, o.stereo.cloud);
    out = ToLocal(stereo::DownsampleOrtho(fine, f, o.stereo.ortho.min_valid_fraction));
  }
  if (seconds)
    *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::vector<LocalOrtho> LoadOrMakeDatasetOrthos(const Dataset& dataset,
                                                const OrthoSourceOptions& o) {
  if (const std::string e = o.Check(); !e.empty()) throw Error("LoadOrMakeDatasetOrthos: " + e);
  const std::string dir = DicorCacheDir(dataset, o);
  const int n = dataset.frame_count();
  auto base = [&dir](int frame) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d", frame);
    return (fs::path(dir) / name).string();
  };
  int missing = 0;
  for (int i = 0; i < n; ++i) missing += !fs::exists(base(i) + ".json");
  if (missing > 0) {
    fs::create_directories(dir);
    nlohmann::json info = {{"version", kDicorOrthoVersion},
                           {"stereo_key", o.stereo.Key()},
                           {"stereo", o.stereo.ToJson()},
                           {"flat_ground_fallback", o.flat_ground_fallback},
                           {"min_plane_cells", o.min_plane_cells},
                           {"plane_outlier_m", o.plane_outlier_m},
                           {"max_plane_rms_m", o.max_plane_rms_m}};
    SaveJsonFileAtomic((fs::path(dir) / "options.json").string(), info);
    stereo::ComputeDataset(dataset, 0, n, o.stereo, o.threads, o.progress);
  }
  std::vector<LocalOrtho> out(n);
  Progress progress("dicor orthoimages", static_cast<size_t>(missing), o.progress && missing > 0);
  // Frames are independent, each written to its own files: on o.threads.
  ParallelFor(n, o.threads, [&](size_t k) {
    const int i = static_cast<int>(k);
    if (fs::exists(base(i) + ".json")) {
      out[i] = ToLocal(stereo::ReadOrtho(base(i)));
      return;
    }
    out[i] = MakeDatasetOrtho(dataset, i, o);
    stereo::Orthoimage s;
    s.frame = "L";
    s.georef = out[i].image.georef;
    s.intensity = out[i].image.data;
    s.valid = out[i].valid;
    stereo::WriteOrtho(base(i), s);  // .exr first, then .json: .json marks a complete frame
    progress.Tick();
  });
  progress.Finish();
  return out;
}

}  // namespace alper::dicor
