#include "alper/stereo/options.h"

#include <cmath>
#include <set>
#include <sstream>

#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/core/sha256.h"

namespace alper::stereo {
namespace {

template <typename T>
std::string Str(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

[[noreturn]] void Bad(const std::string& member, const std::string& value, const std::string& want) {
  throw Error("stereo options: " + member + " = " + value + ": " + want);
}

bool IsMultiple(double a, double b) {
  const double q = a / b;
  return std::abs(q - std::round(q)) < 1e-6 && std::round(q) >= 1;
}

}  // namespace

void DisparityOptions::Check() const {
  static const std::set<std::string> kModes = {"sgbm", "hh", "3way", "hh4"};
  if (!kModes.count(mode)) Bad("disparity.mode", mode, "must be sgbm, hh, 3way or hh4");
  if (num_disparities < 0 || num_disparities % 16 != 0)
    Bad("disparity.num_disparities", Str(num_disparities), "must be 0 (auto) or a multiple of 16");
  if (num_disparities == 0 && !(min_depth_m > 0))
    Bad("disparity.min_depth_m", Str(min_depth_m), "must be > 0 when num_disparities = 0");
  if (block_size < 1 || block_size % 2 == 0 || block_size > 31)
    Bad("disparity.block_size", Str(block_size), "must be odd, 1..31");
  if (p1 <= 0) Bad("disparity.p1", Str(p1), "must be > 0");
  if (p2 <= p1) Bad("disparity.p2", Str(p2), "must be > p1 (" + Str(p1) + ")");
  if (pre_filter_cap < 1 || pre_filter_cap > 63)
    Bad("disparity.pre_filter_cap", Str(pre_filter_cap), "must be 1..63");
  if (uniqueness_ratio < 0 || uniqueness_ratio > 100)
    Bad("disparity.uniqueness_ratio", Str(uniqueness_ratio), "must be 0..100 (%)");
  if (lr_check != "warp" && lr_check != "full" && lr_check != "none")
    Bad("disparity.lr_check", lr_check, "must be warp, full or none");
  if (!(lr_tolerance_px >= 0)) Bad("disparity.lr_tolerance_px", Str(lr_tolerance_px), "must be >= 0");
  if (speckle_window_px < 0) Bad("disparity.speckle_window_px", Str(speckle_window_px), "must be >= 0");
  if (speckle_range_px < 1) Bad("disparity.speckle_range_px", Str(speckle_range_px), "must be >= 1");
  if (!(min_texture_std >= 0 && std::isfinite(min_texture_std)))
    Bad("disparity.min_texture_std", Str(min_texture_std), "must be >= 0 (grey levels)");
}

int DisparityOptions::NumDisparities(double fx_px, double baseline_m) const {
  if (num_disparities > 0) return num_disparities;
  const double d = fx_px * baseline_m / min_depth_m;
  if (!(d > 0 && d <= kMaxDisparities))
    throw Error("stereo: fx " + Str(fx_px) + " px x baseline " + Str(baseline_m) + " m / min_depth_m " +
                Str(min_depth_m) + " m gives " + Str(d) + " px of disparity; expected (0, " +
                Str(kMaxDisparities) + "] (check the calibration)");
  const int n = static_cast<int>(std::ceil(d / 16.0)) * 16;
  return std::max(16, n);
}

void CloudOptions::Check() const {
  if (!(sigma_disparity_px > 0))
    Bad("cloud.sigma_disparity_px", Str(sigma_disparity_px), "must be > 0");
  if (!(max_depth_sigma_m > 0))
    Bad("cloud.max_depth_sigma_m", Str(max_depth_sigma_m), "must be > 0");
  if (!(min_depth_m >= 0)) Bad("cloud.min_depth_m", Str(min_depth_m), "must be >= 0");
}

double CloudOptions::MaxDepth(double fx_px, double baseline_m) const {
  return std::sqrt(max_depth_sigma_m * fx_px * baseline_m / sigma_disparity_px);
}

void DemOptions::Check(double orbital_resolution_m) const {
  if (!(cell_m > 0)) Bad("dem.cell_m", Str(cell_m), "must be > 0");
  if (!IsMultiple(size_x_m, orbital_resolution_m))
    Bad("dem.size_x_m", Str(size_x_m),
        "must be a positive multiple of ortho.orbital_resolution_m (" + Str(orbital_resolution_m) + ")");
  if (!IsMultiple(size_y_m, orbital_resolution_m))
    Bad("dem.size_y_m", Str(size_y_m),
        "must be a positive multiple of ortho.orbital_resolution_m (" + Str(orbital_resolution_m) + ")");
  if (size_x_m / cell_m * size_y_m / cell_m > 64e6)
    Bad("dem.cell_m", Str(cell_m), "gives a grid of more than 64 million cells");
  if (!std::isfinite(center_distance_m))
    Bad("dem.center_distance_m", Str(center_distance_m), "must be finite");
  if (min_count < 1) Bad("dem.min_count", Str(min_count), "must be >= 1");
  if (fill_max_cells < 0) Bad("dem.fill_max_cells", Str(fill_max_cells), "must be >= 0");
}

void OrthoOptions::Check() const {
  if (!(orbital_resolution_m > 0))
    Bad("ortho.orbital_resolution_m", Str(orbital_resolution_m), "must be > 0");
  if (!(min_valid_fraction > 0 && min_valid_fraction <= 1))
    Bad("ortho.min_valid_fraction", Str(min_valid_fraction), "must be in (0, 1]");
}

void StereoOptions::Check() const {
  disparity.Check();
  cloud.Check();
  ortho.Check();
  dem.Check(ortho.orbital_resolution_m);
  if (!IsMultiple(ortho.orbital_resolution_m, dem.cell_m))
    Bad("dem.cell_m", Str(dem.cell_m),
        "must divide ortho.orbital_resolution_m (" + Str(ortho.orbital_resolution_m) +
            ") a whole number of times");
}

int StereoOptions::CoarseFactor() const {
  return static_cast<int>(std::lround(ortho.orbital_resolution_m / dem.cell_m));
}

nlohmann::json StereoOptions::ToJson() const {
  const DisparityOptions& d = disparity;
  return {
      {"disparity",
       {{"mode", d.mode}, {"num_disparities", d.num_disparities}, {"min_depth_m", d.min_depth_m},
        {"block_size", d.block_size}, {"p1", d.p1}, {"p2", d.p2},
        {"pre_filter_cap", d.pre_filter_cap}, {"uniqueness_ratio", d.uniqueness_ratio},
        {"lr_max_diff_px", d.lr_max_diff_px}, {"lr_check", d.lr_check},
        {"lr_tolerance_px", d.lr_tolerance_px}, {"speckle_window_px", d.speckle_window_px},
        {"speckle_range_px", d.speckle_range_px}, {"pad_left", d.pad_left},
        {"min_texture_std", d.min_texture_std}}},
      {"cloud",
       {{"sigma_disparity_px", cloud.sigma_disparity_px},
        {"max_depth_sigma_m", cloud.max_depth_sigma_m}, {"min_depth_m", cloud.min_depth_m}}},
      {"dem",
       {{"cell_m", dem.cell_m}, {"size_x_m", dem.size_x_m}, {"size_y_m", dem.size_y_m},
        {"center_distance_m", dem.center_distance_m}, {"min_count", dem.min_count},
        {"fill_max_cells", dem.fill_max_cells}}},
      {"ortho",
       {{"orbital_resolution_m", ortho.orbital_resolution_m},
        {"min_valid_fraction", ortho.min_valid_fraction}}},
  };
}

StereoOptions StereoOptions::FromJson(const nlohmann::json& j, const std::string& source) {
  StereoOptions o;
  const nlohmann::json defaults = o.ToJson();
  if (!j.is_object()) throw Error(source + ": stereo options must be a JSON object");
  for (const auto& [group, members] : j.items()) {
    if (!defaults.contains(group)) throw Error(source + ": unknown stereo option group '" + group + "'");
    if (!members.is_object()) throw Error(source + ": key '" + group + "' must be an object");
    for (const auto& [name, value] : members.items())
      if (!defaults[group].contains(name))
        throw Error(source + ": unknown stereo option '" + group + "." + name + "'");
  }
  auto get = [&](auto& member, const std::string& key) {
    using T = std::decay_t<decltype(member)>;
    member = JsonGetOr<T>(j, key, source, member);
  };
  DisparityOptions& d = o.disparity;
  get(d.mode, "disparity.mode");
  get(d.num_disparities, "disparity.num_disparities");
  get(d.min_depth_m, "disparity.min_depth_m");
  get(d.block_size, "disparity.block_size");
  get(d.p1, "disparity.p1");
  get(d.p2, "disparity.p2");
  get(d.pre_filter_cap, "disparity.pre_filter_cap");
  get(d.uniqueness_ratio, "disparity.uniqueness_ratio");
  get(d.lr_max_diff_px, "disparity.lr_max_diff_px");
  get(d.lr_check, "disparity.lr_check");
  get(d.lr_tolerance_px, "disparity.lr_tolerance_px");
  get(d.speckle_window_px, "disparity.speckle_window_px");
  get(d.speckle_range_px, "disparity.speckle_range_px");
  get(d.pad_left, "disparity.pad_left");
  get(d.min_texture_std, "disparity.min_texture_std");
  get(o.cloud.sigma_disparity_px, "cloud.sigma_disparity_px");
  get(o.cloud.max_depth_sigma_m, "cloud.max_depth_sigma_m");
  get(o.cloud.min_depth_m, "cloud.min_depth_m");
  get(o.dem.cell_m, "dem.cell_m");
  get(o.dem.size_x_m, "dem.size_x_m");
  get(o.dem.size_y_m, "dem.size_y_m");
  get(o.dem.center_distance_m, "dem.center_distance_m");
  get(o.dem.min_count, "dem.min_count");
  get(o.dem.fill_max_cells, "dem.fill_max_cells");
  get(o.ortho.orbital_resolution_m, "ortho.orbital_resolution_m");
  get(o.ortho.min_valid_fraction, "ortho.min_valid_fraction");
  o.Check();
  return o;
}

std::string StereoOptions::Key() const {
  const nlohmann::json j = {{"version", kStereoAlgorithmVersion}, {"options", ToJson()}};
  return Sha256(j.dump()).substr(0, 12);
}

}  // namespace alper::stereo
