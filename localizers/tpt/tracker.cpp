#include "alper/localizers/tpt/tracker.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::tpt {
namespace {

// Largest reduction a template may undergo before being re-anchored; the
// patches are cut wide enough for it (and some slack for one more step).
double MinScale(const TrackerOptions& o) { return 1.0 / (o.reanchor_scale * 1.5); }

struct Peak {
  cv::Point location{-1, -1};
  double value = -2;
};

// Matches `templ` over the window of half-side `radius` around `center` (px
// of this level). Returns the map and the window's top-left in image px of
// the template centre at map (0, 0). Empty when the window is off the image.
bool MatchWindow(const cv::Mat1b& image, const cv::Mat1f& templ, cv::Point center, int radius,
                 cv::Mat1f* map, cv::Point* origin) {
  const int h = templ.rows / 2;
  cv::Rect roi(center.x - radius - h, center.y - radius - h, 2 * (radius + h) + 1,
               2 * (radius + h) + 1);
  roi &= cv::Rect(0, 0, image.cols, image.rows);
  if (roi.width < templ.cols || roi.height < templ.rows) return false;
  cv::Mat1f window;
  image(roi).convertTo(window, CV_32F);
  cv::matchTemplate(window, templ, *map, cv::TM_CCOEFF_NORMED);
  *origin = cv::Point(roi.x + h, roi.y + h);
  return true;
}

Peak Best(const cv::Mat1f& map) {
  Peak p;
  double max_v;
  cv::minMaxLoc(map, nullptr, &max_v, nullptr, &p.location);
  p.value = max_v;
  return p;
}

// Up to `n` local maxima of `map`, best first, each at least r + 1 px (in x
// or y) from the better ones.
std::vector<Peak> Peaks(const cv::Mat1f& map, int n, int r) {
  std::vector<Peak> all;
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) {
      const float v = map(y, x);
      bool is_max = true;
      for (int dy = -1; dy <= 1 && is_max; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if ((dx || dy) && xx >= 0 && yy >= 0 && xx < map.cols && yy < map.rows &&
              map(yy, xx) > v) {
            is_max = false;
            break;
          }
        }
      if (is_max) all.push_back({cv::Point(x, y), v});
    }
  std::sort(all.begin(), all.end(), [](const Peak& a, const Peak& b) {
    return a.value != b.value ? a.value > b.value
                              : (a.location.y != b.location.y ? a.location.y < b.location.y
                                                              : a.location.x < b.location.x);
  });
  std::vector<Peak> out;
  for (const Peak& p : all) {
    if (static_cast<int>(out.size()) >= n) break;
    bool near = false;
    for (const Peak& q : out)
      near |= std::abs(p.location.x - q.location.x) <= r && std::abs(p.location.y - q.location.y) <= r;
    if (!near) out.push_back(p);
  }
  return out;
}

double Parabola(double left, double centre, double right) {
  const double den = left - 2 * centre + right;
  if (!(den < 0)) return 0;
  return std::clamp(0.5 * (left - right) / den, -0.5, 0.5);
}

std::string Format(const char* fmt, double a, double b) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, a, b);
  return buf;
}

}  // namespace

int TemplateHalf(const TrackerOptions& o, int level) {
  return std::max(o.min_template_half_px, o.template_half_px >> level);
}

FeatureTemplate MakeTemplate(const std::vector<cv::Mat1b>& pyramid, const Eigen::Vector2d& pixel,
                             double range_m, int frame, const TrackerOptions& o) {
  if (static_cast<int>(pyramid.size()) < o.pyramid_levels)
    throw Error("MakeTemplate: the pyramid has " + std::to_string(pyramid.size()) +
                " levels, tracker.pyramid_levels is " + std::to_string(o.pyramid_levels));
  FeatureTemplate t;
  t.range_m = range_m;
  t.frame = frame;
  for (int k = 0; k < o.pyramid_levels; ++k) {
    const int h = TemplateHalf(o, k);
    const int p = static_cast<int>(std::ceil((h + 1) / MinScale(o))) + 1;
    const double s = 1.0 / (1 << k);
    cv::Mat patch;
    cv::getRectSubPix(pyramid[k], cv::Size(2 * p + 1, 2 * p + 1),
                      cv::Point2f(static_cast<float>(pixel.x() * s), static_cast<float>(pixel.y() * s)),
                      patch, CV_32F);
    t.patches.push_back(patch);
    t.half_px.push_back(h);
  }
  return t;
}

cv::Mat1f ScaledTemplate(const FeatureTemplate& t, int level, double scale) {
  const cv::Mat1f& patch = t.patches[level];
  const int h = t.half_px[level];
  const double p = patch.rows / 2;
  // template px = scale * (patch px - p) + h
  const cv::Matx23d m(scale, 0, h - scale * p, 0, scale, h - scale * p);
  cv::Mat1f out;
  cv::warpAffine(patch, out, m, cv::Size(2 * h + 1, 2 * h + 1), cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  return out;
}

double TemplateContrast(const FeatureTemplate& t) {
  const cv::Mat1f tpl = ScaledTemplate(t, 0, 1.0);
  cv::Scalar mean, sd;
  cv::meanStdDev(tpl, mean, sd);
  return sd[0];
}

TrackResult TrackFeature(const std::vector<cv::Mat1b>& pyramid, const TrackRequest& req,
                         const TrackerOptions& o) {
  TrackResult r;
  if (req.feature == nullptr || req.feature->empty()) throw Error("TrackFeature: no template");
  const FeatureTemplate& f = *req.feature;
  const int levels = std::min<int>({o.pyramid_levels, static_cast<int>(pyramid.size()),
                                    static_cast<int>(f.patches.size())});
  r.scale = f.range_m / req.predicted_range_m;
  if (!(r.scale >= MinScale(o)) || !(r.scale <= 4.0)) {
    r.reason = Format("scale change %.2f outside [%.2f, 4]", r.scale, MinScale(o));
    return r;
  }
  // Coarsest level: the whole search window.
  const int top = levels - 1;
  const double s_top = 1.0 / (1 << top);
  cv::Mat1f tpl = ScaledTemplate(f, top, r.scale);
  cv::Scalar mean, sd;
  cv::meanStdDev(tpl, mean, sd);
  if (sd[0] < 0.5) {
    r.reason = "flat template";
    return r;
  }
  const int radius_top = std::max(1, static_cast<int>(std::ceil(o.search_radius_px * s_top)));
  cv::Point center(static_cast<int>(std::lround(req.predicted_pixel.x() * s_top)),
                   static_cast<int>(std::lround(req.predicted_pixel.y() * s_top)));
  cv::Mat1f map;
  cv::Point origin;
  if (!MatchWindow(pyramid[top], tpl, center, radius_top, &map, &origin)) {
    r.reason = "search window outside the image";
    return r;
  }
  // The best distinct peaks of the coarse map, each refined down to level 0:
  // a coarse level can prefer a wrong place that full resolution rejects.
  std::vector<Peak> peaks = Peaks(map, o.coarse_candidates, tpl.rows / 2);
  struct Refined {
    cv::Point at;
    double score = -2, du = 0, dv = 0;
  };
  std::vector<cv::Mat1f> templates(top);
  for (int k = 0; k < top; ++k) templates[k] = ScaledTemplate(f, k, r.scale);
  std::vector<Refined> refined;
  for (const Peak& pk : peaks) {
    Refined c;
    c.at = origin + pk.location;
    c.score = pk.value;
    const cv::Mat1f* last_map = &map;
    cv::Point last_loc = pk.location;
    cv::Mat1f fine;
    bool ok = true;
    for (int k = top - 1; k >= 0 && ok; --k) {
      cv::Point o2;
      if (!MatchWindow(pyramid[k], templates[k], c.at * 2, o.refine_radius_px, &fine, &o2)) {
        ok = false;
        break;
      }
      const Peak p = Best(fine);
      c.at = o2 + p.location;
      c.score = p.value;
      last_map = &fine;
      last_loc = p.location;
    }
    if (!ok) continue;
    const cv::Mat1f& m = *last_map;
    const cv::Point l = last_loc;
    if (l.x > 0 && l.x + 1 < m.cols) c.du = Parabola(m(l.y, l.x - 1), m(l.y, l.x), m(l.y, l.x + 1));
    if (l.y > 0 && l.y + 1 < m.rows) c.dv = Parabola(m(l.y - 1, l.x), m(l.y, l.x), m(l.y + 1, l.x));
    refined.push_back(c);
  }
  if (refined.empty()) {
    r.reason = "search window outside the image";
    return r;
  }
  std::sort(refined.begin(), refined.end(),
            [](const Refined& a, const Refined& b) { return a.score > b.score; });
  const Refined& best = refined.front();
  // The best other candidate that ended elsewhere (a template side away).
  const int apart = 2 * TemplateHalf(o, 0) + 1;
  for (size_t i = 1; i < refined.size(); ++i)
    if (std::abs(refined[i].at.x - best.at.x) > apart / 2 ||
        std::abs(refined[i].at.y - best.at.y) > apart / 2) {
      r.second_zncc = refined[i].score;
      break;
    }
  if (r.second_zncc >= o.min_zncc && r.second_zncc >= best.score - o.ambiguity_margin) {
    r.reason = Format("ambiguous: two peaks %.2f and %.2f", best.score, r.second_zncc);
    return r;
  }
  const cv::Point at = best.at;
  const double score = best.score, du = best.du, dv = best.dv;
  r.zncc = score;
  if (!(score >= o.min_zncc)) {
    r.reason = Format("low correlation %.2f < %.2f", score, o.min_zncc);
    return r;
  }
  r.found = true;
  r.pixel = Eigen::Vector2d(at.x + du, at.y + dv);
  return r;
}

std::vector<TrackResult> TrackFeatures(const std::vector<cv::Mat1b>& pyramid,
                                       const std::vector<TrackRequest>& requests,
                                       const TrackerOptions& options) {
  std::vector<TrackResult> out;
  out.reserve(requests.size());
  for (const auto& r : requests) out.push_back(TrackFeature(pyramid, r, options));
  return out;
}

}  // namespace alper::tpt
