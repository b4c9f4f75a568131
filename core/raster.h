#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

namespace alper {

// Georeferencing of a north-up raster (DESIGN.md, "Frames"): the centre of
// pixel (col, row) is at x = x0 + (col + 0.5) res, y = y0 - (row + 0.5) res,
// where (x0, y0) is the north-west corner.
struct Georef {
  double x0 = 0.0;            // m, west edge of column 0
  double y0 = 0.0;            // m, north edge of row 0
  double resolution_m = 1.0;  // m per pixel
  int width = 0;              // px
  int height = 0;             // px

  // World coordinates of the centre of pixel (col, row); accepts fractions.
  Eigen::Vector2d PixelToWorld(double col, double row) const;
  // Continuous pixel coordinates (col, row) of a world point; integers are
  // pixel centres.
  Eigen::Vector2d WorldToPixel(double x, double y) const;
  bool Contains(double x, double y) const;  // inside the raster's extent
  double x1() const { return x0 + width * resolution_m; }   // east edge
  double y1() const { return y0 - height * resolution_m; }  // south edge

  // Throws alper::Error naming `what` when the georef is unusable or outside
  // the physical ranges below.
  void Validate(const std::string& what) const;
  static constexpr double kMinResolutionM = 1e-4, kMaxResolutionM = 1e4;
  static constexpr int kMaxSidePx = 100000;
  static constexpr int64_t kMaxPixels = 1000000000;
  static constexpr double kMaxCoordinateM = 1e7;
  bool operator==(const Georef& o) const;
};

nlohmann::json GeorefToJson(const Georef& g);
// Reads the georef keys of a sidecar; `source` names the file in errors.
Georef GeorefFromJson(const nlohmann::json& j, const std::string& source);

// A float raster in the world frame: NaN is no-data.
struct Raster {
  Georef georef;
  cv::Mat1f data;  // height x width

  Raster() = default;
  Raster(const Georef& g, float fill);

  // Bilinear interpolation at a world point; NaN outside the raster or when a
  // neighbour used with non-zero weight is NaN.
  float SampleBilinear(double x, double y) const;
  // Nearest pixel value at a world point; NaN outside.
  float SampleNearest(double x, double y) const;
};

// Bilinear sampling of a float image at continuous pixel coordinates (pixel
// centres on integers); NaN outside or next to NaN.
float SampleBilinear(const cv::Mat1f& image, double col, double row);

}  // namespace alper
