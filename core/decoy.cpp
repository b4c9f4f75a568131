#include "alper/core/decoy.h"

#include <cmath>
#include <filesystem>
#include <system_error>

#include <opencv2/core.hpp>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/image_io.h"

namespace alper {

namespace fs = std::filesystem;

void WriteDecoyDataset(const Dataset& source, const std::string& out) {
  std::error_code ec;
  if (fs::exists(out, ec) && !(fs::is_directory(out, ec) && fs::is_empty(out, ec)))
    throw Error(out + ": exists and is not an empty folder; a decoy is written only into a new or empty one");
  const Georef& og = source.ortho_info().georef;
  const Georef& dg = source.dtm_georef();
  const Eigen::Vector2d centre(0.5 * (og.x0 + og.x1()), 0.5 * (og.y0 + og.y1()));
  const Eigen::Vector2d dtm_centre(0.5 * (dg.x0 + dg.x1()), 0.5 * (dg.y0 + dg.y1()));
  if ((centre - dtm_centre).norm() > 1e-6)
    throw Error(source.dir() + ": the orthoimage is centred at (" + std::to_string(centre.x()) + ", " +
                std::to_string(centre.y()) + ") and the DTM at (" + std::to_string(dtm_centre.x()) + ", " +
                std::to_string(dtm_centre.y()) + "); a decoy reflects both through one centre");

  const std::string ortho = DatasetPaths::Ortho(), dtm = DatasetPaths::Dtm(), rocks = DatasetPaths::Rocks();
  fs::create_directories(out);
  for (const auto& entry : fs::recursive_directory_iterator(source.dir())) {
    const std::string rel = fs::relative(entry.path(), source.dir()).generic_string();
    if (rel == "derived" || rel.rfind("derived/", 0) == 0 || rel == DatasetPaths::Manifest()) continue;
    const fs::path target = fs::path(out) / rel;
    if (entry.is_directory()) {
      fs::create_directories(target);
      continue;
    }
    if (!entry.is_regular_file() || rel == ortho || rel == dtm || rel == rocks) continue;
    fs::create_directories(target.parent_path());
    fs::create_hard_link(entry.path(), target, ec);
    if (ec) {
      fs::copy_file(entry.path(), target, ec);
      if (ec) throw Error(target.string() + ": cannot copy " + entry.path().string() + ": " + ec.message());
    }
  }
  // A pixel's centre reflected through the centre of the map is the centre
  // of the pixel reflected in both axes.
  cv::Mat1w ortho_image;
  cv::flip(source.LoadOrtho(), ortho_image, -1);
  WritePng((fs::path(out) / ortho).string(), ortho_image);
  cv::Mat1f dtm_data;
  cv::flip(source.LoadDtm().data, dtm_data, -1);
  WriteExr((fs::path(out) / dtm).string(), dtm_data, "Y");
  // The height under a reflected rock is the reflected DTM's there: z stays.
  std::vector<Rock> reflected = source.rocks();
  for (Rock& r : reflected) {
    r.x = 2 * centre.x() - r.x;
    r.y = 2 * centre.y() - r.y;
  }
  WriteRocks((fs::path(out) / rocks).string(), reflected);

  nlohmann::json manifest = source.manifest();
  fs::path name = fs::path(out).lexically_normal();
  if (!name.has_filename()) name = name.parent_path();  // "D2/"
  manifest["name"] = name.filename().string();
  manifest["decoy_of"] = source.name();
  WriteManifest(out, manifest, source.frame_count());
}

}  // namespace alper
