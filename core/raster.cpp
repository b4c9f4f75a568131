#include "alper/core/raster.h"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper {

Eigen::Vector2d Georef::PixelToWorld(double col, double row) const {
  return {x0 + (col + 0.5) * resolution_m, y0 - (row + 0.5) * resolution_m};
}

Eigen::Vector2d Georef::WorldToPixel(double x, double y) const {
  return {(x - x0) / resolution_m - 0.5, (y0 - y) / resolution_m - 0.5};
}

bool Georef::Contains(double x, double y) const {
  return x >= x0 && x < x1() && y <= y0 && y > y1();
}

void Georef::Validate(const std::string& what) const {
  // Physical ranges (docs/dataset-format.md): a site map, not a planet.
  if (!(resolution_m >= kMinResolutionM && resolution_m <= kMaxResolutionM))
    throw Error(what + ": resolution_m must be in [1e-4, 1e4] m, got " + std::to_string(resolution_m));
  if (width <= 0 || height <= 0 || width > kMaxSidePx || height > kMaxSidePx ||
      static_cast<int64_t>(width) * height > kMaxPixels)
    throw Error(what + ": width and height must be in [1, 100000] px with at most 1e9 pixels, got " +
                std::to_string(width) + " x " + std::to_string(height));
  if (!(std::abs(x0) <= kMaxCoordinateM) || !(std::abs(y0) <= kMaxCoordinateM))
    throw Error(what + ": x0 and y0 must be within +-1e7 m, got " + std::to_string(x0) + ", " +
                std::to_string(y0));
}

bool Georef::operator==(const Georef& o) const {
  return x0 == o.x0 && y0 == o.y0 && resolution_m == o.resolution_m && width == o.width &&
         height == o.height;
}

nlohmann::json GeorefToJson(const Georef& g) {
  return {{"x0", g.x0}, {"y0", g.y0}, {"resolution_m", g.resolution_m},
          {"width", g.width}, {"height", g.height}};
}

Georef GeorefFromJson(const nlohmann::json& j, const std::string& source) {
  Georef g;
  g.x0 = JsonGet<double>(j, "x0", source);
  g.y0 = JsonGet<double>(j, "y0", source);
  g.resolution_m = JsonGet<double>(j, "resolution_m", source);
  g.width = JsonGet<int>(j, "width", source);
  g.height = JsonGet<int>(j, "height", source);
  g.Validate(source);
  return g;
}

Raster::Raster(const Georef& g, float fill) : georef(g), data(g.height, g.width, fill) {}

float SampleBilinear(const cv::Mat1f& image, double col, double row) {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  if (!(col >= 0.0 && row >= 0.0 && col <= image.cols - 1 && row <= image.rows - 1)) return kNaN;
  const int c0 = std::min(static_cast<int>(col), image.cols - 1);
  const int r0 = std::min(static_cast<int>(row), image.rows - 1);
  const double fc = col - c0, fr = row - r0;
  const int c1 = fc > 0.0 ? c0 + 1 : c0;
  const int r1 = fr > 0.0 ? r0 + 1 : r0;
  const double v = (1 - fc) * (1 - fr) * image(r0, c0) + fc * (1 - fr) * image(r0, c1) +
                   (1 - fc) * fr * image(r1, c0) + fc * fr * image(r1, c1);
  return static_cast<float>(v);  // NaN propagates from any used neighbour
}

float Raster::SampleBilinear(double x, double y) const {
  const Eigen::Vector2d p = georef.WorldToPixel(x, y);
  return alper::SampleBilinear(data, p.x(), p.y());
}

float Raster::SampleNearest(double x, double y) const {
  const Eigen::Vector2d p = georef.WorldToPixel(x, y);
  const int c = static_cast<int>(std::lround(p.x())), r = static_cast<int>(std::lround(p.y()));
  if (c < 0 || r < 0 || c >= data.cols || r >= data.rows)
    return std::numeric_limits<float>::quiet_NaN();
  return data(r, c);
}

}  // namespace alper
