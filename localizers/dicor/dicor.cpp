#include "alper/localizers/dicor/dicor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "alper/core/error.h"

namespace alper::dicor {

std::string DicorOptions::Check() const {
  for (const std::string& e :
       {ortho.Check(), preprocess.Check(), buffer.Check(), search.Check(), analysis.Check()})
    if (!e.empty()) return e;
  if (!(window_sigmas > 0)) return "window_sigmas must be > 0";
  if (!(window_margin_m >= 0)) return "window_margin_m must be >= 0";
  if (!(min_window_m > 0) || !(max_window_m >= min_window_m))
    return "need 0 < min_window_m <= max_window_m";
  if (!(local_noise_dn >= 0)) return "local_noise_dn must be >= 0";
  if (confirmations < 0) return "confirmations must be >= 0";
  if (!(max_heading_sigma_deg >= 0)) return "max_heading_sigma_deg must be >= 0";
  if (!(confirm_tolerance_m > 0)) return "confirm_tolerance_m must be > 0";
  if (!(yaw_search_sigmas >= 0)) return "yaw_search_sigmas must be >= 0";
  if (!(yaw_step_deg > 0)) return "yaw_step_deg must be > 0";
  if (!(max_yaw_search_deg >= 0)) return "max_yaw_search_deg must be >= 0";
  if (!(min_yaw_distinctness >= 0)) return "min_yaw_distinctness must be >= 0";
  if (!(yaw_refine_window_m > 0)) return "yaw_refine_window_m must be > 0";
  if (!(yaw_refine_step_deg > 0)) return "yaw_refine_step_deg must be > 0";
  if (!(yaw_sigma_floor_deg > 0)) return "yaw_sigma_floor_deg must be > 0";
  if (!(yaw_distortion_scale >= 0)) return "yaw_distortion_scale must be >= 0";
  return "";
}

std::string DicorReport::BriefReport() const {
  char buf[512];
  if (!match.found) {
    std::snprintf(buf, sizeof buf, "no estimate: %s (buffer %d, mosaic %d layers, %d px)",
                  reason.c_str(), buffer_entries, mosaic_layers, mosaic_valid_px);
    return buf;
  }
  const ScoreAnalysis& a = match.analysis;
  std::snprintf(buf, sizeof buf,
                "%s: shift (%.2f, %.2f) m, ZNCC %.3f, distinctness %.2f, margin t %.1f, lobe %.1f m^2, "
                "sigma %.2f m, %d samples, window +-%.1f x +-%.1f m%s%s%s",
                estimated ? "estimate" : "rejected", match.shift_m.x(), match.shift_m.y(),
                a.peak_score, a.distinctness, a.margin_t, a.lobe_area_m2, a.max_sigma_m, match.fine_samples,
                match.window_x_m, match.window_y_m, match.window_clipped ? " (clipped)" : "",
                a.reject_reason.empty() ? "" : ": ", a.reject_reason.c_str());
  return buf;
}

DicorFactory::DicorFactory(const cv::Mat1f& orbital, const Georef& orbital_georef,
                           double orbital_noise_dn, const std::vector<LocalOrtho>& frames,
                           const DicorOptions& options)
    : options_(options) {
  if (const std::string e = options.Check(); !e.empty()) throw Error("DicorOptions: " + e);
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat1f pre = Preprocess(options.preprocess, orbital, cv::Mat1b(),
                                   orbital_georef.resolution_m, orbital_noise_dn);
  orbital_ = OrbitalReference(pre, orbital_georef, options.search.coarse_factor,
                              options.search.coarse_sample_px);
  frames_.reserve(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!frames[i].empty() &&
        std::abs(frames[i].image.georef.resolution_m - orbital_georef.resolution_m) > 1e-9)
      throw Error("DicorFactory: local orthoimage of frame " + std::to_string(i) + " is at " +
                  std::to_string(frames[i].image.georef.resolution_m) +
                  " m/px, the orbital one at " + std::to_string(orbital_georef.resolution_m));
    frames_.push_back(PrepareFrame(static_cast<int>(i), frames[i], options.preprocess,
                                   options.local_noise_dn));
  }
  prepare_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const PreparedFrame& DicorFactory::frame(int i) const {
  if (i < 0 || i >= frame_count())
    throw Error("DicorFactory: frame " + std::to_string(i) + " out of range [0, " +
                std::to_string(frame_count()) + ")");
  return frames_[i];
}

std::unique_ptr<loc::Localizer> DicorFactory::NewRun(int first_frame, Rng&) const {
  return NewDicorRun(first_frame);
}

std::unique_ptr<DicorLocalizer> DicorFactory::NewDicorRun(int) const {
  return std::make_unique<DicorLocalizer>(*this);
}

DicorLocalizer::DicorLocalizer(const DicorFactory& factory)
    : factory_(factory), buffer_(factory.options().buffer) {}

struct DicorLocalizer::Trial {
  double yaw = 0;
  bool found = false;
  MatchReport match;
  Mosaic mosaic;
};

// The mosaic of `layers` turned by `yaw` about `about` (and moved by
// `moved`), matched within +-(mx, my).
DicorLocalizer::Trial DicorLocalizer::Turned(const std::vector<MosaicLayer>& layers, const Pose2& about, double yaw,
                                             const Eigen::Vector2d& moved, double mx, double my) {
  const DicorOptions& o = factory_.options();
  Trial t;
  t.yaw = yaw;
  std::vector<MosaicLayer> turned = layers;
  const Pose2 turn = Pose2(moved.x(), moved.y(), 0) * about * Pose2(0, 0, yaw) * about.Inverse();
  for (auto& l : turned) l.world_from_level = turn * l.world_from_level;
  const auto m0 = std::chrono::steady_clock::now();
  t.mosaic = BuildMosaic(turned, factory_.orbital().georef(), o.search.coarse_factor);
  report_.mosaic_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - m0).count();
  t.found = MatchMosaic(o.search, o.analysis, factory_.orbital(), t.mosaic, mx, my, &t.match);
  return t;
}

// What the heading search chose: the full match at the best screened turn
// (its yaw the refined one), the refined shift, the heading's σ and why the
// heading is ambiguous (or ""); or why there is no match.
struct DicorLocalizer::HeadingResult {
  bool ok = false;
  std::string failure;
  Trial chosen;
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  std::string yaw_reject;
  double yaw_sigma = 0;
};

DicorLocalizer::HeadingResult DicorLocalizer::SearchHeading(const loc::LocalizerInput& in,
                                                            const std::vector<MosaicLayer>& layers,
                                                            const Pose2& about, int half, double wx, double wy) {
  const DicorOptions& o = factory_.options();
  const Eigen::Vector2d kNone = Eigen::Vector2d::Zero();
  const double step = DegToRad(o.yaw_step_deg);
  HeadingResult h;
  // Screening: the coarse level of the unturned mosaic, turned by every
  // step and searched over the whole window.
  const auto m0 = std::chrono::steady_clock::now();
  const CoarseMosaic base =
      MakeCoarseMosaic(BuildMosaic(layers, factory_.orbital().georef(), o.search.coarse_factor),
                       o.search.coarse_factor);
  std::vector<CoarseScreen> screens(2 * half + 1);
  int sb = -1;
  for (int k = -half; k <= half; ++k) {
    CoarseScreen& sc = screens[k + half];
    ScreenMosaic(o.search, factory_.orbital(),
                 TurnCoarseMosaic(base, factory_.orbital(), about.translation(), k * step), wx, wy, &sc);
    if (sc.found && (sb < 0 || sc.peak > screens[sb].peak)) sb = k + half;
  }
  report_.mosaic_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - m0).count();
  report_.yaw_trials = 2 * half + 1;
  // The best screened turn at full resolution (the unturned mosaic when
  // none scored: its report says why).
  Trial best = Turned(layers, about, sb < 0 ? 0 : (sb - half) * step, kNone, wx, wy);
  if (!best.found || sb < 0) {
    h.failure = best.found ? "no turn of the mosaic scores on the orbital map" : best.match.reason;
    h.chosen = std::move(best);
    return h;
  }
  // A distinct heading as distinct as the best: ambiguous. The best
  // screened turn more than 3 steps away, matched at full resolution.
  const ScoreAnalysis& ba = best.match.analysis;
  int sf = -1;
  for (int k = 0; k < static_cast<int>(screens.size()); ++k)
    if (std::abs(k - sb) > 3 && screens[k].found && (sf < 0 || screens[k].peak > screens[sf].peak)) sf = k;
  double other = -std::numeric_limits<double>::infinity();
  if (sf >= 0) {
    const Trial far = Turned(layers, about, (sf - half) * step, kNone, wx, wy);
    if (far.found) other = far.match.analysis.peak_score;
  }
  report_.yaw_distinctness = std::isfinite(other) && ba.peak_score > ba.median
                                 ? (ba.peak_score - other) / (ba.peak_score - ba.median)
                                 : std::numeric_limits<double>::infinity();
  if (report_.yaw_distinctness < o.min_yaw_distinctness) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "ambiguous heading: distinctness %.2f < %.2f against a turn %.0f deg away",
                  report_.yaw_distinctness, o.min_yaw_distinctness, std::abs(sf - sb) * o.yaw_step_deg);
    h.yaw_reject = buf;
  }
  // Refinement: turns yaw_refine_step_deg apart around the best, each
  // matched within +-yaw_refine_window_m of its shift (extended past +-2
  // steps while the best is at the end), then the vertex of the parabola
  // through the best and its neighbours (their sub-pixel peaks), matched
  // once more for its shift.
  const double fine_step = DegToRad(o.yaw_refine_step_deg);
  const double r = o.yaw_refine_window_m;
  const Eigen::Vector2d s0 = best.match.shift_m;
  std::vector<Trial> near;  // near[j + lo]: turn best + j fine_steps
  int lo = 2;
  for (int j = -2; j <= 2; ++j) near.push_back(Turned(layers, about, best.yaw + j * fine_step, s0, r, r));
  auto peak = [](const Trial& t) {  // sub-pixel: free of the grid's phase
    return t.found ? t.match.analysis.interpolated_peak : -std::numeric_limits<double>::infinity();
  };
  auto argmax = [&] {
    int m = 0;
    for (int k = 1; k < static_cast<int>(near.size()); ++k)
      if (peak(near[k]) > peak(near[m])) m = k;
    return m;
  };
  for (int nb = argmax(); (nb == 0 || nb + 1 == static_cast<int>(near.size())) && near.size() < 9; nb = argmax()) {
    if (nb == 0) {
      near.insert(near.begin(), Turned(layers, about, best.yaw - (lo + 1) * fine_step, s0, r, r));
      ++lo;
    } else {
      near.push_back(Turned(layers, about, best.yaw + (static_cast<int>(near.size()) - lo) * fine_step, s0, r, r));
    }
  }
  const int nb = argmax();
  h.shift = s0;
  double refined_yaw = best.yaw;
  if (near[nb].found) {  // else no local score: the full match stands
    if (nb > 0 && nb + 1 < static_cast<int>(near.size()) && near[nb - 1].found && near[nb + 1].found) {
      const double sm = peak(near[nb - 1]), sc = peak(near[nb]), sp = peak(near[nb + 1]);
      const double curv = sm - 2 * sc + sp;
      if (curv < 0) {
        const double off = std::clamp(0.5 * (sm - sp) / curv, -0.5, 0.5) * fine_step;
        Trial refined = Turned(layers, about, near[nb].yaw + off, s0, r, r);
        if (refined.found) near[nb] = std::move(refined);
      }
    }
    h.shift = s0 + near[nb].match.shift_m;
    refined_yaw = near[nb].yaw;
  }
  // The score-map analysis (distinctness, lobe, covariance) is the full
  // match's at the best screened turn; the shift and heading are the
  // refinement's.
  report_.mosaic_turn_deg = RadToDeg(best.yaw);
  h.chosen = std::move(best);
  h.chosen.yaw = refined_yaw;
  // The heading's std: a floor, plus the turn of the mosaic's far end by
  // the odometry's random walk over the buffer (a span L with variance
  // rate * L turns it by sqrt(rate L) / L rad), scaled (calibrated on the
  // train set's heading errors: docs/dicor.md).
  const double span =
      std::max(1.0, buffer_.entries().empty() ? 0.0 : in.distance_m - buffer_.entries().front().distance_m);
  const double rate = in.odometry.known && in.distance_m > 0 ? in.odometry.random_var_xy / in.distance_m : 0;
  const double distortion = o.yaw_distortion_scale * std::sqrt(rate * span) / span;
  h.yaw_sigma = std::hypot(DegToRad(o.yaw_sigma_floor_deg), distortion);
  h.ok = true;
  return h;
}

// Confirmation: a spurious optimum rarely comes back at the same shift once
// the mosaic has a new layer; the true one does. Why the optimum at `shift`
// is not confirmed yet, or "".
std::string DicorLocalizer::Confirm(const Eigen::Vector2d& shift) {
  const DicorOptions& o = factory_.options();
  const int newest = buffer_.entries().empty() ? -1 : buffer_.entries().back().frame;
  if (has_pending_ && (shift - pending_.shift_m).norm() <= o.confirm_tolerance_m) {
    if (newest != pending_.newest_entry_frame) {
      ++pending_.confirmed;
      pending_.newest_entry_frame = newest;
    }
  } else {
    has_pending_ = true;
    pending_ = {shift, newest, 0};
  }
  report_.confirmations = pending_.confirmed;
  if (pending_.confirmed >= o.confirmations) return "";
  char buf[160];
  std::snprintf(buf, sizeof buf, "unconfirmed optimum: %d of %d confirmations (shift (%.2f, %.2f) m)",
                pending_.confirmed, o.confirmations, shift.x(), shift.y());
  return buf;
}

loc::LocalizerEstimate DicorLocalizer::Process(const loc::LocalizerInput& in) {
  const DicorOptions& o = factory_.options();
  report_ = DicorReport();
  mosaic_ = Mosaic();
  loc::LocalizerEstimate est;
  est.frame = in.frame;
  est.has_yaw = false;
  report_.input_position = in.world_from_rover.translation();
  auto fail = [&](const std::string& why) {
    report_.reason = why;
    est.reason = why;
    return est;
  };
  if (in.frame < 0 || in.frame >= factory_.frame_count())
    return fail("no local orthoimage for frame " + std::to_string(in.frame));
  const PreparedFrame& current = factory_.frame(in.frame);
  const bool kept = buffer_.Update(current, in.world_from_rover, in.distance_m);

  // Layers, oldest first; the current acquisition always on top.
  std::vector<MosaicLayer> layers;
  for (const BufferEntry& e : buffer_.entries())
    layers.push_back({&factory_.frame(e.frame), e.world_from_level});
  if (!kept && !current.empty()) layers.push_back({&current, in.world_from_rover});
  report_.buffer_entries = static_cast<int>(buffer_.entries().size());
  report_.mosaic_layers = static_cast<int>(layers.size());
  if (report_.mosaic_layers < o.buffer.min_entries && report_.mosaic_layers > 0)
    return fail("acquisition buffer filling: " + std::to_string(report_.mosaic_layers) + " of " +
                std::to_string(o.buffer.min_entries) + " acquisitions");

  const double sigma_yaw_deg = RadToDeg(std::sqrt(std::max(in.covariance(2, 2), 0.0)));
  if (o.max_heading_sigma_deg > 0 && sigma_yaw_deg > o.max_heading_sigma_deg) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "heading too uncertain: std %.1f deg > %.1f deg (max_heading_sigma_deg)",
                  sigma_yaw_deg, o.max_heading_sigma_deg);
    return fail(buf);
  }

  const double sx = std::sqrt(std::max(in.covariance(0, 0), 0.0));
  const double sy = std::sqrt(std::max(in.covariance(1, 1), 0.0));
  const double wx =
      std::clamp(o.window_sigmas * sx + o.window_margin_m, o.min_window_m, o.max_window_m);
  const double wy =
      std::clamp(o.window_sigmas * sy + o.window_margin_m, o.min_window_m, o.max_window_m);

  const Pose2 about(in.world_from_rover.x, in.world_from_rover.y, 0);
  const double step = DegToRad(o.yaw_step_deg);
  const double range = std::min(o.yaw_search_sigmas * DegToRad(sigma_yaw_deg), DegToRad(o.max_yaw_search_deg));
  const int half = static_cast<int>(std::floor(range / step));
  HeadingResult h;
  if (half == 0) {
    h.chosen = Turned(layers, about, 0, Eigen::Vector2d::Zero(), wx, wy);
    report_.yaw_trials = 1;
    h.ok = h.chosen.found;
    h.failure = h.chosen.match.reason;
    h.shift = h.chosen.match.shift_m;
  } else {
    h = SearchHeading(in, layers, about, half, wx, wy);
  }
  if (!h.ok) {
    mosaic_ = std::move(h.chosen.mosaic);
    report_.mosaic_valid_px = mosaic_.valid_count;
    report_.match = h.chosen.match;
    return fail(h.failure);
  }
  mosaic_ = std::move(h.chosen.mosaic);
  report_.match = h.chosen.match;
  report_.match.shift_m = h.shift;
  report_.yaw_offset_deg = RadToDeg(h.chosen.yaw);
  report_.mosaic_valid_px = mosaic_.valid_count;

  const ScoreAnalysis& a = report_.match.analysis;
  report_.position = report_.input_position + report_.match.shift_m;
  est.world_from_rover = {report_.position.x(), report_.position.y(),
                          WrapAngle(in.world_from_rover.yaw + h.chosen.yaw)};
  est.has_yaw = half > 0;
  est.covariance.setZero();
  est.covariance.topLeftCorner<2, 2>() = a.covariance;
  // Without a heading search the yaw is the input's.
  est.covariance(2, 2) = half > 0 ? h.yaw_sigma * h.yaw_sigma : in.covariance(2, 2);
  est.score = a.peak_score;
  est.inliers = report_.match.fine_samples;
  std::string reject = a.reject_reason.empty() ? h.yaw_reject : a.reject_reason;
  if (reject.empty() && o.confirmations > 0) reject = Confirm(report_.match.shift_m);
  if (!reject.empty()) {
    if (o.reject_uncertain) return fail(reject);
    est.degraded = true;
    est.reason = reject;
  }
  est.estimated = true;
  report_.estimated = true;
  return est;
}

std::unique_ptr<DicorFactory> MakeDicorFactory(const Dataset& dataset, const DicorOptions& options) {
  if (const std::string e = options.Check(); !e.empty()) throw Error("DicorOptions: " + e);
  const OrthoInfo& info = dataset.ortho_info();
  if (std::abs(options.ortho.stereo.ortho.orbital_resolution_m - info.georef.resolution_m) > 1e-9)
    throw Error(dataset.Path(DatasetPaths::OrthoInfo()) + ": the orbital orthoimage is at " +
                std::to_string(info.georef.resolution_m) + " m/px, ortho.stereo.ortho." +
                "orbital_resolution_m is " +
                std::to_string(options.ortho.stereo.ortho.orbital_resolution_m));
  const std::vector<LocalOrtho> frames = LoadOrMakeDatasetOrthos(dataset, options.ortho);
  cv::Mat1f orbital;
  dataset.LoadOrtho().convertTo(orbital, CV_32F);
  return std::make_unique<DicorFactory>(orbital, info.georef, info.noise_sigma_dn, frames, options);
}

}  // namespace alper::dicor
