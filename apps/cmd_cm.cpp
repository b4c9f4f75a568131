// `alper cm-landmarks`: CM's ground segment, the orbital landmark file of a
// dataset from the simulated operator or the automatic detector.
// `alper cm-extract`: CM's rock extraction on one frame, as a picture and a
// table against the rock catalogue.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/apps/commands.h"
#include "alper/core/csv.h"
#include "alper/core/dataset.h"
#include "alper/core/error.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/core/rng.h"
#include "alper/localizers/cm/cm_localizer.h"
#include "alper/localizers/cm/cm_options_io.h"
#include "alper/localizers/cm/ground_segment.h"
#include "alper/localizers/common/landmarks.h"

namespace alper::apps {
namespace {

struct CmLandmarksArgs {
  std::string dataset, out, source = "operator";
  uint64_t seed = 1;
  double click_px = 1.0, miss = 0.1, spurious = 0.05;
};

void RunCmLandmarks(const CmLandmarksArgs& a) {
  const Dataset ds = Dataset::Open(a.dataset);
  std::vector<loc::OrbitalLandmark> landmarks;
  if (a.source == "operator") {
    cm::SimulatedOperatorOptions o;
    o.click_sigma_px = a.click_px;
    o.miss_rate = a.miss;
    o.spurious_rate = a.spurious;
    o.Check();
    Rng rng(a.seed);
    landmarks = cm::SimulateOperatorPicks(ds.rocks(), ds.ortho_info().georef, o, rng);
  } else {
    cm::OrbitalRockDetectorReport rep;
    for (const auto& d : cm::DetectOrbitalRocks(ds.LoadOrtho(), ds.ortho_info(), cm::OrbitalRockDetectorOptions(), &rep))
      landmarks.push_back(d.landmark);
    if (landmarks.empty()) throw Error(a.dataset + ": the detector found no rock: " + rep.message);
  }
  loc::WriteLandmarks(a.out, landmarks);
  std::printf("%s: %zu orbital landmarks (%s, %zu catalogued rocks) -> %s\n", ds.name().c_str(), landmarks.size(),
              a.source.c_str(), ds.rocks().size(), a.out.c_str());
}

struct CmExtractArgs {
  std::string dataset, out, config;
  int frame = 0;
  int scale = 3;
};

// A blob is "on a rock" when a catalogued rock of at least the extraction's
// smallest diameter is this close (m): the candidates' 1-sigma is 5-15 cm.
constexpr double kOnRockM = 0.5;

void RunCmExtract(const CmExtractArgs& a) {
  const Dataset ds = Dataset::Open(a.dataset);
  if (a.frame < 0 || a.frame >= ds.frame_count())
    throw Error(a.dataset + ": --frame " + std::to_string(a.frame) + " is not in 0.." +
                std::to_string(ds.frame_count() - 1));
  if (a.scale < 1 || a.scale > 8) throw Error("--scale must be in 1..8, got " + std::to_string(a.scale));
  const cm::CmOptions o = cm::WithDatasetDefaults(
      ds, a.config.empty() ? cm::CmOptions() : cm::CmOptionsFromJson(LoadJsonFile(a.config), a.config));
  const Raster dem = o.dem_source == cm::DemSource::kDepth ? cm::DemFromDepth(ds, a.frame)
                                                           : cm::StereoDem(ds, o.stereo, a.frame);
  cm::RockExtractionReport rep;
  cm::RockExtractionDebug dbg;
  cm::ExtractRocks(dem, o.extraction, &rep, &dbg);

  // The catalogue in L: the level frame of the frame's true pose.
  const Pose3& w_from_r = ds.poses()[a.frame].world_from_rover;
  const double yaw = w_from_r.Yaw(), c = std::cos(yaw), s = std::sin(yaw);
  struct Truth {
    Eigen::Vector2d p;
    double diameter, height;
  };
  std::vector<Truth> truth;
  for (const Rock& r : ds.rocks()) {
    const Eigen::Vector2d d(r.x - w_from_r.translation.x(), r.y - w_from_r.translation.y());
    const Eigen::Vector2d l(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
    if (!dem.georef.Contains(l.x(), l.y())) continue;
    const Eigen::Vector2d q = dem.georef.WorldToPixel(l.x(), l.y());
    const int col = static_cast<int>(std::lround(q.x())), row = static_cast<int>(std::lround(q.y()));
    // In view: the DEM has data at the rock (or it is hidden behind something).
    if (col >= 0 && row >= 0 && col < dem.data.cols && row < dem.data.rows && std::isfinite(dem.data(row, col)))
      truth.push_back({l, r.diameter_m, r.height_m});
  }
  // The nearest catalogued rock of at least the extraction's smallest
  // diameter, or nullptr.
  auto nearest = [&](const Eigen::Vector2d& p) -> const Truth* {
    const Truth* best = nullptr;
    for (const Truth& t : truth)
      if (t.diameter >= o.extraction.min_diameter_m && (!best || (t.p - p).norm() < (best->p - p).norm())) best = &t;
    return best;
  };

  // Picture: height above the ground planes, 0..0.5 m (no-data black), blobs
  // kept (green) or rejected (red), catalogued rocks (white crosses).
  const cv::Mat1f& h = dbg.height_above_ground;
  cv::Mat1b gray(h.rows, h.cols, static_cast<uchar>(0));
  for (int r = 0; r < h.rows; ++r)
    for (int k = 0; k < h.cols; ++k)
      if (std::isfinite(h(r, k))) gray(r, k) = static_cast<uchar>(std::clamp(40.0 + 430.0 * h(r, k), 40.0, 255.0));
  cv::Mat3b img;
  cv::applyColorMap(gray, img, cv::COLORMAP_VIRIDIS);
  for (int r = 0; r < h.rows; ++r)
    for (int k = 0; k < h.cols; ++k)
      if (!std::isfinite(h(r, k))) img(r, k) = cv::Vec3b(0, 0, 0);
  cv::resize(img, img, cv::Size(), a.scale, a.scale, cv::INTER_NEAREST);
  auto px = [&](const Eigen::Vector2d& l) {
    const Eigen::Vector2d q = dem.georef.WorldToPixel(l.x(), l.y());
    return cv::Point(static_cast<int>(std::lround((q.x() + 0.5) * a.scale)),
                     static_cast<int>(std::lround((q.y() + 0.5) * a.scale)));
  };
  const double m_to_px = a.scale / dem.georef.resolution_m;
  for (const Truth& t : truth) {
    const cv::Point p = px(t.p);
    cv::drawMarker(img, p, cv::Scalar(255, 255, 255), cv::MARKER_CROSS, std::max(6, static_cast<int>(t.diameter * m_to_px)), 1);
  }
  const std::string out = a.out.empty() ? ds.DerivedDir("cm/extract") : a.out;
  std::filesystem::create_directories(out);
  char stem[64];
  std::snprintf(stem, sizeof stem, "frame_%06d", a.frame);
  CsvWriter csv(out + "/" + stem + "_blobs.csv",
                {"x", "y", "diameter_m", "height_m", "elongation", "range_m", "rim_ratio", "fill_ratio", "verdict",
                 "nearest_rock_m", "nearest_rock_diameter_m", "nearest_rock_height_m"});
  int kept = 0, kept_on_rock = 0;
  for (size_t i = 0; i < dbg.blobs.size(); ++i) {
    const cm::RockCandidate& b = dbg.blobs[i];
    const bool ok = dbg.verdicts[i] == "kept";
    const Truth* t = nearest(b.point_in_level);
    const double d = t ? (t->p - b.point_in_level).norm() : std::numeric_limits<double>::infinity();
    kept += ok;
    kept_on_rock += ok && d <= kOnRockM;
    cv::circle(img, px(b.point_in_level), std::max(4, static_cast<int>(0.5 * b.diameter_m * m_to_px)),
               ok ? cv::Scalar(0, 255, 0) : cv::Scalar(0, 0, 255), ok ? 2 : 1);
    csv.WriteRow({std::to_string(b.point_in_level.x()), std::to_string(b.point_in_level.y()), std::to_string(b.diameter_m),
                  std::to_string(b.height_m), std::to_string(b.elongation), std::to_string(b.range_m),
                  std::to_string(b.rim_ratio), std::to_string(b.fill_ratio), dbg.verdicts[i],
                  t ? std::to_string(d) : "nan", t ? std::to_string(t->diameter) : "nan",
                  t ? std::to_string(t->height) : "nan"});
  }
  int visible = 0, found = 0;
  for (const Truth& t : truth) {
    if (t.diameter < 0.3) continue;
    ++visible;
    bool hit = false;
    for (size_t i = 0; i < dbg.blobs.size(); ++i)
      hit |= dbg.verdicts[i] == "kept" && (dbg.blobs[i].point_in_level - t.p).norm() <= kOnRockM;
    found += hit;
  }
  WritePng(out + "/" + stem + "_extraction.png", img);
  std::printf("%s frame %d: %d blobs, %d kept, %d of them within %.1f m of a catalogued rock; "
              "%d of %d catalogued rocks >= 0.3 m with DEM data found%s%s\n",
              ds.name().c_str(), a.frame, rep.blobs, kept, kept_on_rock, kOnRockM, found, visible,
              rep.message.empty() ? "" : "; ", rep.message.c_str());
  std::printf("  -> %s/%s_extraction.png (height above ground 0-0.5 m; green kept, red rejected, + catalogue), "
              "%s_blobs.csv\n", out.c_str(), stem, stem);
}

}  // namespace

void AddCmExtractCommand(CLI::App& app) {
  auto a = std::make_shared<CmExtractArgs>();
  auto* cmd = app.add_subcommand(
      "cm-extract", "CM rock extraction on one frame: picture and blob table against the rock catalogue");
  cmd->add_option("DATASET", a->dataset, "dataset folder")->required();
  cmd->add_option("--frame", a->frame, "frame index")->capture_default_str();
  cmd->add_option("--config", a->config, "CM options JSON (as a campaign's method options; default: the defaults)");
  cmd->add_option("--out", a->out, "output folder (default DATASET/derived/cm/extract)");
  cmd->add_option("--scale", a->scale, "picture pixels per DEM cell (1-8)")->capture_default_str();
  cmd->callback([a] { RunCmExtract(*a); });
}

void AddCmLandmarksCommand(CLI::App& app) {
  auto a = std::make_shared<CmLandmarksArgs>();
  auto* cmd = app.add_subcommand(
      "cm-landmarks", "CM ground segment: write a dataset's orbital landmark file (id, x, y, sigma_m)");
  cmd->add_option("DATASET", a->dataset, "dataset folder")->required();
  cmd->add_option("--out", a->out, "landmark file to write (CSV)")->required();
  cmd->add_option("--source", a->source, "'operator' (simulated, from the rock catalogue) or 'detector' (orthoimage)")
      ->check(CLI::IsMember({"operator", "detector"}))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "operator: seed of the clicks")->capture_default_str();
  cmd->add_option("--click-px", a->click_px, "operator: click error, px (1-sigma per axis)")->capture_default_str();
  cmd->add_option("--miss", a->miss, "operator: share of visible rocks not picked")->capture_default_str();
  cmd->add_option("--spurious", a->spurious, "operator: spurious picks, share of the true picks")->capture_default_str();
  cmd->callback([a]() { RunCmLandmarks(*a); });
}

}  // namespace alper::apps
