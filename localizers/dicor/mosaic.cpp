#include "alper/localizers/dicor/mosaic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::dicor {

PreparedFrame PrepareFrame(int frame, const LocalOrtho& ortho, const PreprocessOptions& options,
                           double noise_sigma) {
  PreparedFrame p;
  p.frame = frame;
  if (ortho.empty()) return p;
  p.georef_in_level = ortho.image.georef;
  p.valid = ortho.ValidMask();
  p.image = Preprocess(options, ortho.image.data, p.valid, ortho.image.georef.resolution_m,
                       noise_sigma);
  p.valid_count = cv::countNonZero(p.valid);
  if (p.valid_count == 0) return p;
  p.valid_box = cv::boundingRect(p.valid);
  double sx = 0, sy = 0;
  for (int r = 0; r < p.valid.rows; ++r)
    for (int c = 0; c < p.valid.cols; ++c)
      if (p.valid(r, c)) {
        const Eigen::Vector2d q = p.georef_in_level.PixelToWorld(c, r);
        sx += q.x();
        sy += q.y();
      }
  p.centroid_in_level = {sx / p.valid_count, sy / p.valid_count};
  return p;
}

std::string BufferOptions::Check() const {
  if (!(min_footprint_shift_m >= 0)) return "buffer.min_footprint_shift_m must be >= 0";
  if (!(max_driven_m > 0)) return "buffer.max_driven_m must be > 0";
  if (!(max_distance_m > 0)) return "buffer.max_distance_m must be > 0";
  if (max_entries < 1) return "buffer.max_entries must be >= 1";
  if (min_entries < 1) return "buffer.min_entries must be >= 1";
  return "";
}

AcquisitionBuffer::AcquisitionBuffer(const BufferOptions& options) : options_(options) {
  if (const std::string e = options.Check(); !e.empty()) throw Error("AcquisitionBuffer: " + e);
}

bool AcquisitionBuffer::Update(const PreparedFrame& frame, const Pose2& world_from_level,
                               double distance_m) {
  // Forget what is too far behind.
  while (!entries_.empty()) {
    const BufferEntry& e = entries_.front();
    const double driven = distance_m - e.distance_m;
    const double dist = (e.world_from_level.translation() - world_from_level.translation()).norm();
    if (driven > options_.max_driven_m || dist > options_.max_distance_m)
      entries_.pop_front();
    else
      break;
  }
  if (frame.empty()) return false;
  const Eigen::Vector2d centroid = world_from_level * frame.centroid_in_level;
  const bool keep = entries_.empty() || (centroid - entries_.back().footprint_centroid_in_world)
                                                .norm() >= options_.min_footprint_shift_m;
  if (keep) {
    entries_.push_back({frame.frame, world_from_level, distance_m, centroid});
    while (static_cast<int>(entries_.size()) > options_.max_entries) entries_.pop_front();
  }
  return keep;
}

Mosaic BuildMosaic(const std::vector<MosaicLayer>& layers, const Georef& orbital, int align_px) {
  if (align_px < 1) throw Error("BuildMosaic: align_px must be >= 1");
  if (layers.size() > 254) throw Error("BuildMosaic: at most 254 layers");
  Mosaic m;
  const double res = orbital.resolution_m;
  // Bounding box of every layer's valid box, in orbital pixel coordinates.
  double cmin = std::numeric_limits<double>::max(), rmin = cmin;
  double cmax = std::numeric_limits<double>::lowest(), rmax = cmax;
  bool any = false;
  for (const MosaicLayer& l : layers) {
    if (l.frame == nullptr) throw Error("BuildMosaic: null layer");
    if (l.frame->empty()) continue;
    any = true;
    const cv::Rect& b = l.frame->valid_box;
    for (int k = 0; k < 4; ++k) {
      const double c = (k & 1) ? b.x + b.width - 0.5 : b.x - 0.5;
      const double r = (k & 2) ? b.y + b.height - 0.5 : b.y - 0.5;
      const Eigen::Vector2d p_w = l.world_from_level * l.frame->georef_in_level.PixelToWorld(c, r);
      const Eigen::Vector2d px = orbital.WorldToPixel(p_w.x(), p_w.y());
      cmin = std::min(cmin, px.x());
      cmax = std::max(cmax, px.x());
      rmin = std::min(rmin, px.y());
      rmax = std::max(rmax, px.y());
    }
  }
  if (!any) return m;
  // Only pixels within a map's size of the orbital map can ever be
  // compared with it: a layer placed farther (an input pose far off) is cut.
  const double mw = orbital.width, mh = orbital.height;
  cmin = std::max(cmin, -mw);
  cmax = std::min(cmax, 2 * mw);
  rmin = std::max(rmin, -mh);
  rmax = std::min(rmax, 2 * mh);
  if (!(cmin <= cmax && rmin <= rmax)) return m;
  const int a = align_px;
  auto floor_to = [a](double v) { return static_cast<int>(std::floor(std::floor(v) / a)) * a; };
  m.col0 = floor_to(cmin);
  m.row0 = floor_to(rmin);
  int w = static_cast<int>(std::ceil(cmax)) - m.col0 + 1;
  int h = static_cast<int>(std::ceil(rmax)) - m.row0 + 1;
  w = (w + a - 1) / a * a;
  h = (h + a - 1) / a * a;
  m.georef = {orbital.x0 + m.col0 * res, orbital.y0 - m.row0 * res, res, w, h};
  m.image = cv::Mat1f(h, w, 0.f);
  m.valid = cv::Mat1b(h, w, uchar(0));
  m.layer = cv::Mat1b(h, w, uchar(255));

  // A pixel takes the last layer that covers it: layers from the top down,
  // each filling only what the ones above left (the same mosaic as painting
  // them bottom up, without resampling the overlaps).
  for (size_t li = layers.size(); li-- > 0;) {
    const PreparedFrame& f = *layers[li].frame;
    if (f.empty()) continue;
    const Pose2 level_from_world = layers[li].world_from_level.Inverse();
    const Georef& g = f.georef_in_level;
    // Mosaic pixels covered by this layer's valid box.
    double lc0 = 1e30, lc1 = -1e30, lr0 = 1e30, lr1 = -1e30;
    const cv::Rect& b = f.valid_box;
    for (int k = 0; k < 4; ++k) {
      const double c = (k & 1) ? b.x + b.width - 0.5 : b.x - 0.5;
      const double r = (k & 2) ? b.y + b.height - 0.5 : b.y - 0.5;
      const Eigen::Vector2d p_w = layers[li].world_from_level * g.PixelToWorld(c, r);
      const Eigen::Vector2d px = m.georef.WorldToPixel(p_w.x(), p_w.y());
      lc0 = std::min(lc0, px.x());
      lc1 = std::max(lc1, px.x());
      lr0 = std::min(lr0, px.y());
      lr1 = std::max(lr1, px.y());
    }
    if (!(lc1 >= 0 && lc0 <= w - 1 && lr1 >= 0 && lr0 <= h - 1)) continue;  // off the mosaic
    const int c_begin = static_cast<int>(std::floor(std::max(lc0, 0.0)));
    const int c_end = static_cast<int>(std::ceil(std::min(lc1, w - 1.0)));
    const int r_begin = static_cast<int>(std::floor(std::max(lr0, 0.0)));
    const int r_end = static_cast<int>(std::ceil(std::min(lr1, h - 1.0)));
    // Affine map mosaic pixel -> layer pixel.
    const Eigen::Vector2d o_w = m.georef.PixelToWorld(0, 0);
    auto to_layer = [&](const Eigen::Vector2d& p_w) {
      const Eigen::Vector2d p_l = level_from_world * p_w;
      return g.WorldToPixel(p_l.x(), p_l.y());
    };
    const Eigen::Vector2d q00 = to_layer(o_w);
    const Eigen::Vector2d dcol = to_layer(m.georef.PixelToWorld(1, 0)) - q00;
    const Eigen::Vector2d drow = to_layer(m.georef.PixelToWorld(0, 1)) - q00;
    // Per row, the columns whose layer position has a neighbour inside the
    // valid box (x in [b.x - 1, b.x + b.width), y likewise), widened by a
    // pixel: outside them no neighbour is valid and the pixel stays empty.
    auto span = [](double base, double step, double lo, double hi, double* c0, double* c1) {
      if (step == 0) {
        if (base < lo || base >= hi) *c1 = -1e30;
        return;
      }
      double a = (lo - base) / step, z = (hi - base) / step;
      if (a > z) std::swap(a, z);
      *c0 = std::max(*c0, a - 1);
      *c1 = std::min(*c1, z + 1);
    };
    for (int r = r_begin; r <= r_end; ++r) {
      const Eigen::Vector2d row0 = q00 + r * drow;
      double s0 = c_begin, s1 = c_end;
      span(row0.x(), dcol.x(), b.x - 1.0, b.x + b.width, &s0, &s1);
      span(row0.y(), dcol.y(), b.y - 1.0, b.y + b.height, &s0, &s1);
      if (!(s0 <= s1)) continue;
      const int first = std::max(c_begin, static_cast<int>(std::floor(s0)));
      const int last = std::min(c_end, static_cast<int>(std::ceil(s1)));
      for (int c = first; c <= last; ++c) {
        if (m.valid(r, c)) continue;
        const Eigen::Vector2d q = q00 + c * dcol + r * drow;
        if (!SampleValid(f.image, f.valid, q.x(), q.y(), &m.image(r, c))) continue;
        m.valid(r, c) = 255;
        m.layer(r, c) = static_cast<uchar>(li);
      }
    }
  }
  m.valid_count = cv::countNonZero(m.valid);
  return m;
}

}  // namespace alper::dicor
