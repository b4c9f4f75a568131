#include "alper/localizers/cm/ground_segment.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::cm {

void SimulatedOperatorOptions::Check() const {
  auto req = [](bool ok, const std::string& what) {
    if (!ok) throw Error("SimulatedOperatorOptions: " + what);
  };
  req(min_diameter_m >= 0, "min_diameter_m must be >= 0");
  req(click_sigma_px >= 0, "click_sigma_px must be >= 0");
  req(miss_rate >= 0 && miss_rate <= 1, "miss_rate must be in [0, 1]");
  req(spurious_rate >= 0 && spurious_rate <= 10, "spurious_rate must be in [0, 10]");
  req(declared_sigma_px > 0, "declared_sigma_px must be > 0");
  req(border_px >= 0, "border_px must be >= 0");
}

std::vector<loc::OrbitalLandmark> SimulateOperatorPicks(const std::vector<Rock>& catalogue, const Georef& g,
                                                        const SimulatedOperatorOptions& o, Rng& rng) {
  o.Check();
  g.Validate("orthoimage");
  const double res = g.resolution_m;
  const double bx0 = g.x0 + o.border_px * res, bx1 = g.x1() - o.border_px * res;
  const double by0 = g.y1() + o.border_px * res, by1 = g.y0 - o.border_px * res;
  std::vector<loc::OrbitalLandmark> out;
  for (const auto& r : catalogue) {
    if (r.diameter_m < o.min_diameter_m) continue;
    if (r.x < bx0 || r.x > bx1 || r.y < by0 || r.y > by1) continue;
    // Draw the click even for a miss, so that the miss rate does not change
    // the other picks' errors.
    const double ex = rng.Normal() * o.click_sigma_px * res, ey = rng.Normal() * o.click_sigma_px * res;
    if (rng.Uniform() < o.miss_rate) continue;
    out.push_back({r.id, Eigen::Vector2d(r.x + ex, r.y + ey), o.declared_sigma_px * res});
  }
  const size_t n_true = out.size();
  const double expected = o.spurious_rate * n_true;
  int n_spurious = static_cast<int>(std::floor(expected));
  if (rng.Uniform() < expected - n_spurious) ++n_spurious;
  for (int k = 0; k < n_spurious; ++k)
    out.push_back({1000000000LL + k, Eigen::Vector2d(rng.Uniform(bx0, bx1), rng.Uniform(by0, by1)),
                   o.declared_sigma_px * res});
  return out;
}

void OrbitalRockDetectorOptions::Check() const {
  auto req = [](bool ok, const std::string& what) {
    if (!ok) throw Error("OrbitalRockDetectorOptions: " + what);
  };
  req(!scales_px.empty(), "scales_px must not be empty");
  for (double s : scales_px) req(s > 0.2 && s < 20, "every scale must be in (0.2, 20) px");
  req(shadow_length_ratio >= 0, "shadow_length_ratio must be >= 0");
  req(background_window_px >= 3, "background_window_px must be >= 3");
  req(min_contrast_sigmas > 0, "min_contrast_sigmas must be > 0");
  req(min_darkness >= 0 && min_darkness < 1, "min_darkness must be in [0, 1)");
  req(nms_radius_px >= 1, "nms_radius_px must be >= 1");
  req(declared_sigma_px > 0, "declared_sigma_px must be > 0");
  req(max_detections >= 1, "max_detections must be >= 1");
}

std::vector<OrbitalRockDetection> DetectOrbitalRocks(const cv::Mat1w& ortho, const OrthoInfo& info,
                                                     const OrbitalRockDetectorOptions& o,
                                                     OrbitalRockDetectorReport* report_out) {
  o.Check();
  info.georef.Validate("orthoimage");
  if (ortho.rows != info.georef.height || ortho.cols != info.georef.width)
    throw Error("DetectOrbitalRocks: the image is " + std::to_string(ortho.cols) + "x" + std::to_string(ortho.rows) +
                " but its georef says " + std::to_string(info.georef.width) + "x" +
                std::to_string(info.georef.height));
  const auto t0 = std::chrono::steady_clock::now();
  OrbitalRockDetectorReport rep;
  std::vector<OrbitalRockDetection> out;
  auto finish = [&](const std::string& msg) {
    rep.message = msg;
    rep.detections = static_cast<int>(out.size());
    rep.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (report_out) *report_out = rep;
    return out;
  };
  if (ortho.empty()) return finish("empty orthoimage");

  // Relative darkness against the local background: the black top-hat
  // (grey closing minus image) over the closing, insensitive to albedo
  // patches larger than the structuring element.
  cv::Mat1f img;
  ortho.convertTo(img, CV_32F);
  cv::Mat1f closed;
  const int win = std::max(3, static_cast<int>(o.background_window_px) | 1);
  cv::morphologyEx(img, closed, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(win, win)));
  cv::Mat1f dark(img.size());
  for (int r = 0; r < img.rows; ++r)
    for (int c = 0; c < img.cols; ++c)
      dark(r, c) = closed(r, c) > 1.f ? (closed(r, c) - img(r, c)) / closed(r, c) : 0.f;

  // Matched filter of the dark pattern: a Gaussian elongated away from the
  // sun (the shaded side and the cast shadow), whose centre lies
  // rock_offset_ratio * scale beyond the rock centre, where the kernel is
  // anchored: the response peaks on the rock.
  const double az = DegToRad(info.sun.azimuth_deg);
  const cv::Point2d away(-std::sin(az), std::cos(az));  // image (col, row): row down = south
  const cv::Point2d across(-away.y, away.x);
  cv::Mat1f best(img.size(), -1e30f), best_scale(img.size(), 0.f), best_dark(img.size(), 0.f);
  for (double s : o.scales_px) {
    const double s_along = s * (1.0 + o.shadow_length_ratio);
    const double off = o.rock_offset_ratio * s;
    const int half = static_cast<int>(std::ceil(3.0 * s_along + off)) + 1;
    cv::Mat1f k(2 * half + 1, 2 * half + 1);
    double l2 = 0;
    for (int r = -half; r <= half; ++r)
      for (int c = -half; c <= half; ++c) {
        const double u = (c - off * away.x) * away.x + (r - off * away.y) * away.y;
        const double v = c * across.x + r * across.y;
        const double val = std::exp(-0.5 * (u * u / (s_along * s_along) + v * v / (s * s)));
        k(r + half, c + half) = static_cast<float>(val);
        l2 += val * val;
      }
    k /= static_cast<float>(std::sqrt(l2));
    const double ksum = cv::sum(k)[0];  // response / ksum = mean darkness under the kernel
    cv::Mat1f resp;
    cv::filter2D(dark, resp, CV_32F, k, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
    // Robust level and noise of the response (median, MAD over a subsample).
    std::vector<float> sample;
    for (int r = 0; r < resp.rows; r += 2)
      for (int c = 0; c < resp.cols; c += 2) sample.push_back(resp(r, c));
    std::nth_element(sample.begin(), sample.begin() + sample.size() / 2, sample.end());
    const float med = sample[sample.size() / 2];
    for (auto& x : sample) x = std::abs(x - med);
    std::nth_element(sample.begin(), sample.begin() + sample.size() / 2, sample.end());
    const float noise = std::max(1e-9f, 1.4826f * sample[sample.size() / 2]);
    rep.noise = std::max(rep.noise, static_cast<double>(noise));
    for (int r = 0; r < resp.rows; ++r)
      for (int c = 0; c < resp.cols; ++c) {
        const float z = (resp(r, c) - med) / noise;
        if (z > best(r, c)) {
          best(r, c) = z;
          best_scale(r, c) = static_cast<float>(s);
          best_dark(r, c) = static_cast<float>(resp(r, c) / ksum);
        }
      }
  }
  // Non-maximum suppression and threshold.
  const int nr = static_cast<int>(std::ceil(o.nms_radius_px));
  cv::Mat1f dil;
  cv::dilate(best, dil, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * nr + 1, 2 * nr + 1)));
  const int border = 2;
  for (int r = border; r < best.rows - border; ++r)
    for (int c = border; c < best.cols - border; ++c) {
      const float z = best(r, c);
      if (z < o.min_contrast_sigmas || z < dil(r, c) || best_dark(r, c) < o.min_darkness) continue;
      ++rep.peaks;
      // Sub-pixel peak by a quadratic on the 3x3 neighbourhood.
      const double dx = 0.5 * (best(r, c + 1) - best(r, c - 1)) /
                        std::min(-1e-6, static_cast<double>(best(r, c + 1) + best(r, c - 1) - 2 * z));
      const double dy = 0.5 * (best(r + 1, c) - best(r - 1, c)) /
                        std::min(-1e-6, static_cast<double>(best(r + 1, c) + best(r - 1, c) - 2 * z));
      OrbitalRockDetection d;
      const Eigen::Vector2d w = info.georef.PixelToWorld(c - std::clamp(dx, -0.5, 0.5), r - std::clamp(dy, -0.5, 0.5));
      d.landmark.point_in_world = w;
      d.landmark.sigma_m = o.declared_sigma_px * info.georef.resolution_m;
      d.response_sigmas = z;
      d.scale_px = best_scale(r, c);
      out.push_back(d);
    }
  std::stable_sort(out.begin(), out.end(), [](const OrbitalRockDetection& a, const OrbitalRockDetection& b) {
    return a.response_sigmas > b.response_sigmas;
  });
  if (out.size() > static_cast<size_t>(o.max_detections)) out.resize(o.max_detections);
  for (size_t i = 0; i < out.size(); ++i) out[i].landmark.id = static_cast<long long>(i + 1);
  return finish(out.empty() ? "no rock + shadow pattern above the threshold" : "");
}

}  // namespace alper::cm
