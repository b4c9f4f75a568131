#include "alper/localizers/tpt/tpt.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/localizers/common/rigid2d.h"
#include "alper/localizers/common/uncertainty.h"

namespace alper::tpt {
namespace {

std::string Fmt(const char* fmt, double a, double b = 0, double c = 0) {
  char buf[200];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

// The category of a tracker reason: its words before the first digit or ':'.
std::string Category(const std::string& reason) {
  size_t end = reason.find_first_of("0123456789:(");
  std::string c = reason.substr(0, end);
  while (!c.empty() && c.back() == ' ') c.pop_back();
  return c;
}

// The pixel of a measured rock's top (the measurement's point), or `pixel`
// when the measurement found no rock or the top projects far from it.
Eigen::Vector2d SnapToRock(const TptFrame& frame, const LandmarkMeasurement& m,
                           const Eigen::Vector2d& pixel) {
  if (!m.on_rock) return pixel;
  Eigen::Vector2d px;
  double depth;
  if (!ProjectLevelPoint(frame, m.point_in_level, &px, &depth)) return pixel;
  const int w = frame.camera.width, h = frame.camera.height;
  if ((px - pixel).norm() > 40 || px.x() < 0 || px.y() < 0 || px.x() > w - 1 || px.y() > h - 1)
    return pixel;
  return px;
}

// A tie-point of the rigid fit: its local landmark in O with that point's
// covariance (measurement, what it stands for, drift since seen) against
// the orbital landmark.
loc::Correspondence2d TieCorrespondence(const Eigen::Vector2d& point_in_odom, const Eigen::Matrix2d& covariance,
                                        const TiePoint& orbital) {
  loc::Correspondence2d c;
  c.src = point_in_odom;
  c.src_covariance = covariance;
  c.dst = orbital.point_in_world;
  c.dst_covariance = orbital.sigma_m * orbital.sigma_m * Eigen::Matrix2d::Identity();
  return c;
}

// The readings of the operator's clicks (MeasureLandmarkHypotheses: the
// rocks near each click and the no-rock reading) and the costs that choose
// one per click: a reading's closeness to its click, and how far the
// distance between two readings is from that of their orbital tie-points.
struct ClickReadings {
  std::vector<const TiePoint*> tie;                      // per click
  std::vector<std::vector<LandmarkMeasurement>> readings;  // per click, its readings
  const PoseOptions* po = nullptr;
  size_t size() const { return tie.size(); }
  double Unary(size_t i, size_t k) const {
    const double score = readings[i][k].score;
    return score > 0 ? -2 * std::log(score) : po->no_rock_cost;
  }
  double Pair(size_t i, size_t ki, size_t j, size_t kj) const {
    const double d_local = (readings[i][ki].point_in_level - readings[j][kj].point_in_level).head<2>().norm();
    const TiePoint& a = *tie[i];
    const TiePoint& b = *tie[j];
    const double d_orbital = (a.point_in_world - b.point_in_world).norm();
    const double var = 2 * po->landmark_extent_sigma_m * po->landmark_extent_sigma_m + a.sigma_m * a.sigma_m +
                       b.sigma_m * b.sigma_m;
    return (d_local - d_orbital) * (d_local - d_orbital) / var;
  }
};

using Shortlist = std::vector<std::pair<double, std::vector<size_t>>>;  // by cost, best first

// The operator's tie-points form a rigid constellation on the orbital
// image: the combinations of readings (one per click) whose distances
// between each other are the orbital ones (a click that slipped onto
// another rock breaks them), with the closeness of each reading to its
// click as a prior. Exhaustive while small: the `keep` cheapest, and the
// cheapest in *best; by coordinate descent beyond (an empty shortlist).
Shortlist ShortlistReadings(const ClickReadings& r, size_t keep, std::vector<size_t>* best) {
  const size_t n = r.size();
  Shortlist shortlist;
  std::vector<size_t> choice(n, 0);
  size_t combos = 1;
  for (const auto& x : r.readings) combos = combos > 100000 ? combos : combos * x.size();
  if (combos <= 100000) {
    std::function<void(size_t, double)> search = [&](size_t i, double cost) {
      if (shortlist.size() >= keep && cost >= shortlist.back().first) return;
      if (i == n) {
        shortlist.insert(std::upper_bound(shortlist.begin(), shortlist.end(), cost,
                                          [](double c, const auto& x) { return c < x.first; }),
                         {cost, choice});
        if (shortlist.size() > keep) shortlist.pop_back();
        return;
      }
      for (size_t k = 0; k < r.readings[i].size(); ++k) {
        double c = cost + r.Unary(i, k);
        for (size_t j = 0; j < i; ++j) c += r.Pair(i, k, j, choice[j]);
        choice[i] = k;
        search(i + 1, c);
      }
    };
    search(0, 0.0);
    *best = shortlist.front().second;
    return shortlist;
  }
  best->assign(n, 0);
  for (int sweep = 0; sweep < 5; ++sweep)
    for (size_t i = 0; i < n; ++i) {
      double best_c = std::numeric_limits<double>::infinity();
      for (size_t k = 0; k < r.readings[i].size(); ++k) {
        double c = r.Unary(i, k);
        for (size_t j = 0; j < n; ++j)
          if (j != i) c += r.Pair(i, k, j, (*best)[j]);
        if (c < best_c) {
          best_c = c;
          (*best)[i] = k;
        }
      }
    }
  return shortlist;
}

// A reading's landmark in O and the covariances the pose fit gives it.
struct Placed {
  Eigen::Vector2d xy;
  Eigen::Matrix2d measurement_cov, identity_cov;
};

Placed PlaceReading(const loc::LocalizerInput& in, const TptFrame& frame, const TiePoint& tp,
                    const LandmarkMeasurement& m, const PoseOptions& po) {
  const Eigen::Matrix2d r_in = in.world_from_rover.rotation();
  const Eigen::Vector3d eye = frame.level_from_camera.translation;
  Placed p;
  p.xy = in.world_from_rover * Eigen::Vector2d(m.point_in_level.head<2>());
  p.measurement_cov = r_in * m.covariance_xy * r_in.transpose();
  // The click's error moves the measured point: across the ray by its
  // angle, along the ray (grazing view of the ground) by up to
  // click_radial_factor_max times more, unless the window found the rock.
  Eigen::Vector2d ray = (m.point_in_level - eye).head<2>();
  const double range = std::max(ray.norm(), 1e-3);
  ray /= range;
  const double lateral = m.depth_m * tp.sigma_px / frame.camera.fx;
  const double height = std::max(eye.z() - m.point_in_level.z(), 0.1);
  // On a rock, the measured top does not depend on where the click fell on
  // it: a third of the click's lateral effect remains.
  const double across = m.on_rock ? lateral / 3 : lateral;
  const double radial = m.on_rock ? across : lateral * std::min(range / height, po.click_radial_factor_max);
  Eigen::Matrix2d basis;
  basis.col(0) = r_in * ray;
  basis.col(1) = r_in * Eigen::Vector2d(-ray.y(), ray.x());
  p.identity_cov = basis * Eigen::Vector2d(radial * radial, across * across).asDiagonal() * basis.transpose() +
                   po.landmark_extent_sigma_m * po.landmark_extent_sigma_m * Eigen::Matrix2d::Identity();
  return p;
}

// The pair cost weighs every distance alike, by the landmarks' extent and
// the orbital σ; the fit knows that a far rock's stereo error runs along
// its ray (0.27 m at 10-14 m) and a no-rock reading's click error too.
// Among the shortlisted combinations, the one of least prior + fit χ² is
// the constellation read (into *best): the pair cost alone preferred
// neighbours whose distances happened to match better than the right
// rocks' noisy ones.
void ChooseByFit(const loc::LocalizerInput& in, const TptFrame& frame, const ClickReadings& r,
                 const Shortlist& shortlist, std::vector<size_t>* best_choice) {
  if (shortlist.size() <= 1) return;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [pair_cost_sum, ch] : shortlist) {
    std::vector<loc::Correspondence2d> corr;
    double prior = 0;
    for (size_t t = 0; t < r.size(); ++t) {
      const Placed p = PlaceReading(in, frame, *r.tie[t], r.readings[t][ch[t]], *r.po);
      corr.push_back(TieCorrespondence(p.xy, p.measurement_cov + p.identity_cov, *r.tie[t]));
      prior += r.Unary(t, ch[t]);
    }
    const loc::Rigid2dFit fit = loc::FitRigid2d(corr);
    if (fit.success && prior + fit.chi2 < best) {
      best = prior + fit.chi2;
      *best_choice = ch;
    }
  }
}

}  // namespace

// A visual feature and its local landmark.
struct TptLocalizer::Feature {
  size_t landmark = 0;                 // index in landmarks_
  bool from_operator = false;
  bool lost = false;
  FeatureTemplate anchor;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  int last_frame = -1;
  double zncc = 1;
  Eigen::Vector3d point_in_odom = Eigen::Vector3d::Zero();  // x, y in O; z height in W
  Eigen::Vector2d first_in_odom = Eigen::Vector2d::Zero();  // x, y in O when created
  double distance_at_creation = 0;
  Eigen::Matrix2d measurement_cov = Eigen::Matrix2d::Zero();  // in O, m²
  Eigen::Matrix2d identity_cov = Eigen::Matrix2d::Zero();     // tracked point vs landmark, m²
  // When last observed: the distance driven, the input's position covariance
  // and the odometry model's random-walk variances then.
  double distance_at_observation = 0;
  Eigen::Matrix2d input_cov_at_observation = Eigen::Matrix2d::Zero();
  double random_var_xy_at_observation = 0, random_var_yaw_at_observation = 0;
  void Observed(const loc::LocalizerInput& in) {
    distance_at_observation = in.distance_m;
    input_cov_at_observation = in.covariance.topLeftCorner<2, 2>();
    random_var_xy_at_observation = in.odometry.random_var_xy;
    random_var_yaw_at_observation = in.odometry.random_var_yaw;
  }
};

TptLocalizer::TptLocalizer(const TptFactory& factory, int first_frame, TiePointSet tie_points)
    : factory_(factory),
      options_(factory.options()),
      first_frame_(first_frame),
      tie_points_(std::move(tie_points)) {
  for (const TiePoint& p : tie_points_.points) {
    // The click's σ is the closeness prior of its readings (Start).
    if (p.has_feature && !(p.sigma_px > 0 && std::isfinite(p.sigma_px)))
      throw Error("TptLocalizer: tie-point " + std::to_string(p.id) +
                  ": sigma_px must be a positive number, got " + std::to_string(p.sigma_px));
    landmarks_.push_back({p, false});
  }
  if (tie_points_.NumTiePoints() > 0 && tie_points_.Frame() != first_frame)
    disabled_reason_ = "the tie-points are of frame " + std::to_string(tie_points_.Frame()) +
                       ", the run starts at frame " + std::to_string(first_frame);
}

TptLocalizer::~TptLocalizer() = default;

std::vector<FeatureView> TptLocalizer::features() const {
  std::vector<FeatureView> out;
  for (const auto& f : features_)
    out.push_back({landmarks_[f->landmark].point.id, f->from_operator, f->lost, f->last_frame,
                   f->pixel, f->point_in_odom, f->zncc});
  return out;
}

Pose2 TptLocalizer::BestPose(const loc::LocalizerInput& in, Eigen::Matrix3d* cov) const {
  if (!has_fix_) {
    *cov = in.covariance;
    return in.world_from_rover;
  }
  // The fix moved by odometry: its covariance plus what odometry added since.
  Eigen::Matrix3d growth = (in.covariance - input_covariance_at_fix_).diagonal().cwiseMax(0.0).asDiagonal();
  *cov = fix_covariance_ + growth;
  return world_from_odom_ * in.world_from_rover;
}

double TptLocalizer::RoverHeight(const Pose2& pose) const {
  const float z = factory_.dtm().SampleBilinear(pose.x, pose.y);
  return std::isfinite(z) ? z : last_rover_height_;
}

void TptLocalizer::Lose(Feature& f, const std::string& category, const std::string& reason) {
  stats_.last_loss = reason.empty() ? category : reason;
  f.lost = true;
  landmarks_[f.landmark].paired = false;
  ++stats_.lost;
  ++stats_.lost_reasons[category];
}

void TptLocalizer::ForgetOldMemories(double distance_m) {
  const PoseOptions& po = options_.pose;
  features_.erase(std::remove_if(features_.begin(), features_.end(),
                                 [&](const std::unique_ptr<Feature>& f) {
                                   return f->lost &&
                                          (!po.use_lost_landmarks ||
                                           distance_m - f->distance_at_observation >
                                               po.lost_max_distance_m);
                                 }),
                  features_.end());
}

void TptLocalizer::Start(const loc::LocalizerInput& in, const TptFrame& frame) {
  const TrackerOptions& to = options_.tracker;
  const PoseOptions& po = options_.pose;
  const double z_rover = RoverHeight(in.world_from_rover);
  last_rover_height_ = z_rover;
  if (!disabled_reason_.empty()) return;

  // The readings of each click: the rocks near it and the no-rock reading,
  // each rock as close as the click's stated σ makes it. With a fixed 10 px
  // an exact click could be read as a neighbour 15-20 px away whose
  // distances suit a wrong orbital constellation, which the fit then passed.
  std::vector<size_t> ties;
  ClickReadings r;
  r.po = &po;
  for (size_t i = 0; i < landmarks_.size(); ++i) {
    const TiePoint& tp = landmarks_[i].point;
    if (!tp.has_feature) continue;
    MeasureOptions click = options_.measure;
    click.closeness_sigma_px = tp.sigma_px;
    auto h = MeasureLandmarkHypotheses(frame, tp.pixel, click, to.tracking_sigma_px,
                                       to.min_range_m, to.max_range_m, po.click_hypotheses);
    if (!h.front().valid) {
      ++stats_.lost;
      ++stats_.lost_reasons["no disparity at the operator's click"];
      continue;
    }
    ties.push_back(i);
    r.tie.push_back(&landmarks_[i].point);
    r.readings.push_back(std::move(h));
  }
  std::vector<size_t> best_choice;
  const Shortlist shortlist = ShortlistReadings(r, static_cast<size_t>(po.reading_shortlist), &best_choice);
  ChooseByFit(in, frame, r, shortlist, &best_choice);

  for (size_t t = 0; t < ties.size(); ++t) {
    const size_t i = ties[t];
    const TiePoint& tp = landmarks_[i].point;
    const LandmarkMeasurement& m = r.readings[t][best_choice[t]];
    const Placed placed = PlaceReading(in, frame, tp, m, po);
    auto f = std::make_unique<Feature>();
    f->landmark = i;
    f->from_operator = true;
    // The feature is the rock the click stands for, when one was read: its
    // top, which is also the most distinctive thing to track.
    const Eigen::Vector2d pixel = SnapToRock(frame, m, tp.pixel);
    f->anchor = MakeTemplate(frame.pyramid, pixel, m.depth_m, frame.frame, to);
    f->pixel = pixel;
    f->last_frame = frame.frame;
    f->zncc = 1;
    f->point_in_odom.head<2>() = placed.xy;
    f->point_in_odom.z() = m.point_in_level.z() + z_rover;
    f->measurement_cov = placed.measurement_cov;
    f->identity_cov = placed.identity_cov;
    f->Observed(in);
    f->first_in_odom = f->point_in_odom.head<2>();
    f->distance_at_creation = in.distance_m;
    landmarks_[i].paired = true;
    features_.push_back(std::move(f));
  }
}

void TptLocalizer::Track(const loc::LocalizerInput& in, const TptFrame& frame) {
  const TrackerOptions& to = options_.tracker;
  const Pose2 odom_to_rover = in.world_from_rover.Inverse();
  const Eigen::Matrix2d r_in = in.world_from_rover.rotation();
  Eigen::Matrix3d cov;
  const double z_rover = RoverHeight(BestPose(in, &cov));
  const int w = frame.camera.width, h = frame.camera.height;
  std::vector<Feature*> active;
  std::vector<TrackRequest> requests;
  for (auto& fp : features_) {
    Feature& f = *fp;
    if (f.lost) continue;
    const Eigen::Vector2d xy_l = odom_to_rover * Eigen::Vector2d(f.point_in_odom.head<2>());
    const Eigen::Vector3d p_l(xy_l.x(), xy_l.y(), f.point_in_odom.z() - z_rover);
    Eigen::Vector2d px;
    double depth;
    if (!ProjectLevelPoint(frame, p_l, &px, &depth) || depth < to.min_range_m) {
      Lose(f, "behind or too near", "");
      continue;
    }
    if (depth > to.max_range_m) {
      Lose(f, "too far", "");
      continue;
    }
    const double margin = to.template_half_px + 2;
    if (px.x() < margin || px.y() < margin || px.x() > w - 1 - margin || px.y() > h - 1 - margin) {
      Lose(f, "left the field of view", "");
      continue;
    }
    active.push_back(&f);
    requests.push_back({&f.anchor, px, depth});
  }
  const std::vector<TrackResult> results = TrackFeatures(frame.pyramid, requests, to);
  for (size_t i = 0; i < active.size(); ++i) {
    Feature& f = *active[i];
    const TrackResult& r = results[i];
    if (!r.found) {
      Lose(f, Category(r.reason), r.reason);
      continue;
    }
    const Eigen::Vector2d xy_l = odom_to_rover * Eigen::Vector2d(f.point_in_odom.head<2>());
    const Eigen::Vector3d expected(xy_l.x(), xy_l.y(), f.point_in_odom.z() - z_rover);
    const LandmarkMeasurement m =
        MeasureLandmark(frame, r.pixel, options_.measure, to.tracking_sigma_px, to.min_range_m,
                        to.max_range_m, &expected, 0.5 * to.max_jump_m);
    if (!m.valid) {
      Lose(f, "no disparity", m.reason);
      continue;
    }
    Eigen::Vector3d p;
    p.head<2>() = in.world_from_rover * Eigen::Vector2d(m.point_in_level.head<2>());
    p.z() = m.point_in_level.z() + z_rover;
    const double jump = (p.head<2>() - f.point_in_odom.head<2>()).norm();
    if (jump > to.max_jump_m) {
      Lose(f, "3D jump", Fmt("3D jump %.2f m > %.2f m", jump, to.max_jump_m));
      continue;
    }
    // A landmark does not move: against where it was first measured (in O,
    // which drifts by odometry), a feature sliding onto a neighbour
    // step by step is caught too.
    const double slide = (p.head<2>() - f.first_in_odom).norm();
    const double allowed = to.max_jump_m + options_.pose.drift_per_m *
                                               (in.distance_m - f.distance_at_creation);
    if (slide > allowed) {
      Lose(f, "slid", Fmt("slid %.2f m > %.2f m from its first position", slide, allowed));
      continue;
    }
    f.point_in_odom = p;
    f.measurement_cov = r_in * m.covariance_xy * r_in.transpose();
    f.pixel = r.pixel;
    f.zncc = r.zncc;
    f.last_frame = frame.frame;
    f.Observed(in);
    ++stats_.tracked;
    const double scale = f.anchor.range_m / m.depth_m;
    if (scale > to.reanchor_scale || scale < 1.0 / to.reanchor_scale || r.zncc < to.reanchor_zncc)
      f.anchor = MakeTemplate(frame.pyramid, r.pixel, m.depth_m, frame.frame, to);
  }
  // Two features on the same spot follow the same thing: keep the better.
  const double too_close = options_.tracker.template_half_px;
  for (size_t i = 0; i < features_.size(); ++i)
    for (size_t j = i + 1; j < features_.size(); ++j) {
      Feature& a = *features_[i];
      Feature& b = *features_[j];
      if (a.lost || b.lost || a.last_frame != frame.frame || b.last_frame != frame.frame) continue;
      if ((a.pixel - b.pixel).norm() < too_close) Lose(a.zncc < b.zncc ? a : b, "merged", "");
    }
}

void TptLocalizer::CollectTies(const loc::LocalizerInput& in, std::vector<Feature*>* used,
                               std::vector<loc::Correspondence2d>* corr) const {
  const PoseOptions& po = options_.pose;
  used->clear();
  corr->clear();
  for (auto& fp : features_) {
    Feature& f = *fp;
    const bool current = !f.lost && f.last_frame == in.frame;
    const double since = in.distance_m - f.distance_at_observation;
    if (!current && !(po.use_lost_landmarks && since <= po.lost_max_distance_m)) continue;
    const double drift = po.drift_per_m * since;
    // A landmark no longer seen is where the odometry placed it then; it
    // may have moved relative to the rover by the odometry's error since:
    // the random walks since, the systematic drift over that distance, and
    // the heading it turned the landmark by about the rover (a random walk
    // grows as the root of the distance, faster than drift_per_m over the
    // first metres). Without a model, the input covariance's growth.
    Eigen::Matrix2d odometry = Eigen::Matrix2d::Zero();
    if (!current) {
      const loc::OdometryErrorModel& m = in.odometry;
      if (m.known) {
        const double range = (f.point_in_odom.head<2>() - in.world_from_rover.translation()).norm();
        const double sys = m.scale_sigma * since + 0.5 * m.heading_rate_sigma * since * since;
        const double turn = m.heading_rate_sigma * since * range;
        const double var = std::max(0.0, m.random_var_xy - f.random_var_xy_at_observation) +
                           std::max(0.0, m.random_var_yaw - f.random_var_yaw_at_observation) * range * range +
                           sys * sys + turn * turn;
        odometry = var * Eigen::Matrix2d::Identity();
      } else {
        odometry = (in.covariance.topLeftCorner<2, 2>() - f.input_cov_at_observation).diagonal().cwiseMax(0.0).asDiagonal();
      }
    }
    used->push_back(&f);
    corr->push_back(TieCorrespondence(f.point_in_odom.head<2>(),
                                      f.measurement_cov + f.identity_cov +
                                          drift * drift * Eigen::Matrix2d::Identity() + odometry,
                                      landmarks_[f.landmark].point));
  }
}

// Constellation check: the distances between local landmarks are the
// orbital ones whatever the pose. A landmark that breaks most of its pairs
// (a feature that slid onto another rock, a wrong creation) is dropped, the
// worst first, while it breaks at least two and more than any other.
void TptLocalizer::DropConstellationBreakers(const loc::LocalizerInput& in, std::vector<Feature*>* used,
                                             std::vector<loc::Correspondence2d>* corr_out) {
  const PoseOptions& po = options_.pose;
  const std::vector<loc::Correspondence2d>& corr = *corr_out;
  const double k2 = po.pair_sigmas * po.pair_sigmas;
  while (corr.size() >= 3) {
    std::vector<int> broken(corr.size(), 0);
    for (size_t i = 0; i < corr.size(); ++i)
      for (size_t j = i + 1; j < corr.size(); ++j) {
        const double d_local = (corr[i].src - corr[j].src).norm();
        const double d_orbital = (corr[i].dst - corr[j].dst).norm();
        const double var = 0.5 * (corr[i].src_covariance.trace() + corr[i].dst_covariance.trace() +
                                  corr[j].src_covariance.trace() + corr[j].dst_covariance.trace());
        if ((d_local - d_orbital) * (d_local - d_orbital) > k2 * var) {
          ++broken[i];
          ++broken[j];
        }
      }
    const size_t worst = std::max_element(broken.begin(), broken.end()) - broken.begin();
    int second = 0;
    for (size_t i = 0; i < broken.size(); ++i)
      if (i != worst) second = std::max(second, broken[i]);
    if (broken[worst] < 2 || broken[worst] <= second) break;
    Feature& bad = *(*used)[worst];
    ++stats_.outliers;
    if (!bad.lost) Lose(bad, "breaks the constellation", "");
    bad.distance_at_observation = -1e9;  // never used again
    CollectTies(in, used, corr_out);
  }
}

// The rigid fit, its worst tie-point dropped while beyond the outlier gate
// and more than min_tie_points remain.
loc::Rigid2dFit TptLocalizer::FitWithoutOutliers(const loc::LocalizerInput& in, std::vector<Feature*>* used,
                                                 std::vector<loc::Correspondence2d>* corr_out) {
  const PoseOptions& po = options_.pose;
  const std::vector<loc::Correspondence2d>& corr = *corr_out;
  loc::Rigid2dFitOptions fo;
  fo.use_pivot = true;
  fo.pivot_in_src = in.world_from_rover.translation();
  fo.scale_covariance_by_residuals = true;
  fo.only_inflate = true;
  const double gate = loc::Chi2Quantile(2, po.outlier_probability);
  loc::Rigid2dFit fit;
  while (true) {
    if (corr.size() < 2) break;
    fit = loc::FitRigid2d(corr, fo);
    if (!fit.success || static_cast<int>(corr.size()) <= po.min_tie_points) break;
    // The worst residual, against its covariance.
    const Eigen::Matrix2d r = fit.dst_from_src.rotation();
    size_t worst = 0;
    double worst_m2 = -1;
    for (size_t i = 0; i < corr.size(); ++i) {
      const Eigen::Vector2d res = corr[i].dst - fit.dst_from_src * corr[i].src;
      const Eigen::Matrix2d s = corr[i].dst_covariance + r * corr[i].src_covariance * r.transpose();
      const double m2 = res.dot(s.ldlt().solve(res));
      if (m2 > worst_m2) {
        worst_m2 = m2;
        worst = i;
      }
    }
    if (worst_m2 <= gate) break;
    Feature& bad = *(*used)[worst];
    ++stats_.outliers;
    if (!bad.lost) {
      Lose(bad, "outlier of the pose fit", "");
    }
    bad.distance_at_observation = -1e9;  // never used again
    CollectTies(in, used, corr_out);
  }
  return fit;
}

namespace {

// Why a fit of n tie-points that succeeded is refused, or "".
std::string RefuseFit(const loc::Rigid2dFit& fit, int n, const loc::LocalizerInput& in, const PoseOptions& po) {
  // The residuals as a whole must be those of the stated covariances: a
  // constellation read on the wrong rocks can fit no better than metres.
  // Not with 2 tie-points: one degree of freedom, and the estimate is
  // flagged degraded anyway.
  if (po.consistency_probability > 0 && n >= 3) {
    const double limit = loc::Chi2Quantile(2 * n - 3, po.consistency_probability);
    if (fit.chi2 > limit) {
      char b[96];
      std::snprintf(b, sizeof b, "inconsistent fit: chi2 %.1f > %.1f (%d tie-points, rms %.2f m)",
                    fit.chi2, limit, n, fit.rms_m);
      return b;
    }
  }
  // A fit that passes but does not know its heading: three or four rocks
  // 8-13 m away inside a 60 deg wedge, a metre or two apart, or one of them
  // read as the window's median (its click error along the ray). Its
  // covariance (stated, or the residuals' when larger) says so, and those
  // are the tail of the heading errors (tpt_initial.json, 10 px: of 728
  // fits, the 34 of sigma beyond 4 deg were 5.5 deg and 1.04 m off on
  // average, the others 0.95 deg). Not with 2 tie-points: flagged degraded
  // already, and reported apart.
  if (n >= 3 && po.max_heading_sigma_deg > 0) {
    const double sigma_deg = RadToDeg(std::sqrt(std::max(fit.covariance(2, 2), 0.0)));
    if (sigma_deg > po.max_heading_sigma_deg) {
      char b[96];
      std::snprintf(b, sizeof b, "heading too uncertain: sigma %.1f deg > %.1f deg (%d tie-points)",
                    sigma_deg, po.max_heading_sigma_deg, n);
      return b;
    }
  }
  // A fit the rover's own belief cannot hold: two tie-points read on the
  // wrong rocks fit exactly, and a fix 17 m and 100 deg from an input known
  // to 5 cm was accepted and then carried by the features it created
  // (tpt_traverse_drift.json; docs/tpt.md). The input is dead reckoning,
  // independent of the earlier fixes, so a wrong fix cannot vouch for the
  // next one.
  if (po.prior_probability > 0) {
    const Pose2 pose = fit.dst_from_src * in.world_from_rover;
    const Eigen::Vector3d d(pose.x - in.world_from_rover.x, pose.y - in.world_from_rover.y,
                            WrapAngle(pose.yaw - in.world_from_rover.yaw));
    const double m2 = d.dot((in.covariance + fit.covariance).ldlt().solve(d));
    const double limit = loc::Chi2Quantile(3, po.prior_probability);
    if (!(m2 <= limit)) {
      char b[128];
      std::snprintf(b, sizeof b, "inconsistent with the input pose: %.2f m, %.1f deg off, chi2 %.0f > %.1f (%d tie-points)",
                    d.head<2>().norm(), RadToDeg(d.z()), m2, limit, n);
      return b;
    }
  }
  return "";
}

}  // namespace

loc::LocalizerEstimate TptLocalizer::Estimate(const loc::LocalizerInput& in) {
  const PoseOptions& po = options_.pose;
  loc::LocalizerEstimate e;
  e.frame = in.frame;
  std::vector<Feature*> used;
  std::vector<loc::Correspondence2d> corr;
  CollectTies(in, &used, &corr);
  DropConstellationBreakers(in, &used, &corr);
  const loc::Rigid2dFit fit = FitWithoutOutliers(in, &used, &corr);
  const int n = static_cast<int>(corr.size());
  e.inliers = n;
  const bool enough = n >= po.min_tie_points || (n == 2 && po.degraded_with_two);
  const std::string refusal = enough && fit.success ? RefuseFit(fit, n, in, po) : "";
  if (!enough || !fit.success || !refusal.empty()) {
    e.reason = !enough ? "too few tie-points: " + std::to_string(n) + " < " +
                             std::to_string(po.min_tie_points)
               : !fit.success ? "fit failed: " + fit.message
                              : refusal;
    if (has_fix_ && po.propagate) {
      Eigen::Matrix3d cov;
      e.world_from_rover = BestPose(in, &cov);
      e.covariance = cov;
      e.estimated = true;
      e.degraded = true;
      ++stats_.propagated;
    }
    return e;
  }
  world_from_odom_ = fit.dst_from_src;
  fix_covariance_ = fit.covariance;
  input_covariance_at_fix_ = in.covariance;
  has_fix_ = true;
  e.estimated = true;
  e.degraded = n < po.min_tie_points;
  e.world_from_rover = world_from_odom_ * in.world_from_rover;
  e.covariance = fit.covariance;
  e.score = fit.rms_m;
  if (!e.degraded) {
    ++stats_.estimates;
    return e;
  }
  ++stats_.degraded;
  e.reason = "degraded: 2 tie-points";
  // The fit stays the run's fix: it places the features created next, and a
  // propagating run answers it, degraded as its answers are.
  if (!po.report_degraded && !po.propagate) {
    e.estimated = false;
    e.reason += ", not reported";
  }
  return e;
}

namespace {

// Where a landmark at world (x, y, z_world) shows in the frame for a pose.
struct Projector {
  const TptFrame& frame;
  double z_rover;
  bool operator()(const Pose2& p, const Eigen::Vector2d& xy, double z_world, Eigen::Vector2d* px,
                  double* depth) const {
    const Eigen::Vector2d l = p.Inverse() * xy;
    return ProjectLevelPoint(frame, Eigen::Vector3d(l.x(), l.y(), z_world - z_rover), px, depth);
  }
};

// The pixel's Jacobian in (pose x, y, yaw, landmark x, y, height), by
// central differences; false when a step leaves the image.
bool PredictionJacobian(const Projector& predict, const Pose2& pose, const Eigen::Vector2d& landmark, double z_world,
                        Eigen::Matrix<double, 2, 6>* j) {
  const double steps[6] = {1e-3, 1e-3, 1e-4, 1e-3, 1e-3, 1e-3};
  for (int k = 0; k < 6; ++k) {
    Pose2 pp = pose, pm = pose;
    Eigen::Vector2d xp = landmark, xm = landmark;
    double zp = z_world, zm = z_world;
    const double s = steps[k];
    if (k == 0) { pp.x += s; pm.x -= s; }
    if (k == 1) { pp.y += s; pm.y -= s; }
    if (k == 2) { pp.yaw += s; pm.yaw -= s; }
    if (k == 3) { xp.x() += s; xm.x() -= s; }
    if (k == 4) { xp.y() += s; xm.y() -= s; }
    if (k == 5) { zp += s; zm -= s; }
    Eigen::Vector2d a, b;
    double d;
    const bool ok = predict(pp, xp, zp, &a, &d) && predict(pm, xm, zm, &b, &d);
    j->col(k) = (a - b) / (2 * s);
    if (!ok) return false;
  }
  return true;
}

struct Spot {
  double contrast;
  Eigen::Vector2d pixel;
};

// Contrast (grey-level σ over the template area, from integral images) at
// every pixel of the Mahalanobis window of pixel covariance `pix_cov`
// around `centre` (half-axes hu, hv px, floored at min_window_px), most
// contrasted first; false when the window leaves too little image.
bool ContrastSpots(const TptFrame& frame, const Eigen::Vector2d& centre, const Eigen::Matrix2d& pix_cov, int hu,
                   int hv, int th, const CreationOptions& co, std::vector<Spot>* spots_out) {
  const int cu = static_cast<int>(std::lround(centre.x()));
  const int cv_ = static_cast<int>(std::lround(centre.y()));
  cv::Rect roi(cu - hu - th, cv_ - hv - th, 2 * (hu + th) + 1, 2 * (hv + th) + 1);
  roi &= cv::Rect(0, 0, frame.camera.width, frame.camera.height);
  std::vector<Spot>& spots = *spots_out;
  spots.clear();
  if (roi.width <= 2 * th + 1 || roi.height <= 2 * th + 1) return false;
  cv::Mat sum, sqsum;
  cv::integral(frame.pyramid[0](roi), sum, sqsum, CV_64F, CV_64F);
  const double area = (2 * th + 1) * (2 * th + 1);
  // Mahalanobis window with a floor of min_window_px.
  Eigen::Matrix2d shape = pix_cov / (co.window_sigmas * co.window_sigmas);
  shape += (co.min_window_px * co.min_window_px / 4.0) * Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d shape_inv = shape.inverse();
  for (int y = th; y + th < roi.height; ++y)
    for (int x = th; x + th < roi.width; ++x) {
      const Eigen::Vector2d px(roi.x + x, roi.y + y);
      const Eigen::Vector2d d = px - centre;
      if (d.dot(shape_inv * d) > 1.0) continue;
      const int x0 = x - th, y0 = y - th, x1 = x + th + 1, y1 = y + th + 1;
      const double s1 = sum.at<double>(y1, x1) - sum.at<double>(y0, x1) - sum.at<double>(y1, x0) + sum.at<double>(y0, x0);
      const double s2 =
          sqsum.at<double>(y1, x1) - sqsum.at<double>(y0, x1) - sqsum.at<double>(y1, x0) + sqsum.at<double>(y0, x0);
      const double mean = s1 / area;
      const double var = std::max(0.0, s2 / area - mean * mean);
      spots.push_back({std::sqrt(var), px});
    }
  std::sort(spots.begin(), spots.end(), [](const Spot& a, const Spot& b) { return a.contrast > b.contrast; });
  return true;
}

}  // namespace

struct TptLocalizer::CreationCandidate {
  size_t landmark;
  double range;
  Eigen::Vector2d pixel;
  double z_world;
};

std::vector<TptLocalizer::CreationCandidate> TptLocalizer::CreationCandidates(const Pose2& pose, double z_rover,
                                                                              const TptFrame& frame) const {
  const CreationOptions& co = options_.creation;
  const Eigen::Vector3d eye = frame.level_from_camera.translation;
  const CameraModel& cam = frame.camera;
  const double margin = options_.tracker.template_half_px + options_.measure.window_px / 2 + 2;
  const Projector predict{frame, z_rover};
  std::vector<CreationCandidate> candidates;
  for (size_t i = 0; i < landmarks_.size(); ++i) {
    if (landmarks_[i].paired) continue;
    const Eigen::Vector2d xy = landmarks_[i].point.point_in_world;
    const Eigen::Vector2d l = pose.Inverse() * xy;
    const double range = (l - eye.head<2>()).norm();
    if (range < co.min_range_m || range > co.max_range_m) continue;
    float z = factory_.dtm().SampleBilinear(xy.x(), xy.y());
    if (!std::isfinite(z)) z = static_cast<float>(z_rover);
    const double z_world = z + co.landmark_height_m;
    Eigen::Vector2d px;
    double depth;
    if (!predict(pose, xy, z_world, &px, &depth)) continue;
    if (px.x() < margin || px.y() < margin || px.x() > cam.width - 1 - margin || px.y() > cam.height - 1 - margin)
      continue;
    candidates.push_back({i, range, px, z_world});
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const CreationCandidate& a, const CreationCandidate& b) { return a.range < b.range; });
  return candidates;
}

bool TptLocalizer::CreateFeature(const loc::LocalizerInput& in, const TptFrame& frame, const Pose2& pose,
                                 const Eigen::Matrix3d& pose_cov, double z_rover, const CreationCandidate& c,
                                 std::string* failure) {
  const CreationOptions& co = options_.creation;
  const TrackerOptions& to = options_.tracker;
  const TiePoint& lm = landmarks_[c.landmark].point;
  // Where the landmark's rock can be (its σ, and the pose's heading acting
  // at its range): a pose that cannot tell the rock from its neighbours
  // pairs one of them, which then confirms the pose's own error, as does
  // every feature created after it.
  const double lm_var = lm.sigma_m * lm.sigma_m + co.created_sigma_m * co.created_sigma_m;
  const Eigen::Matrix2d lm_cov =
      (lm_var + options_.pose.landmark_extent_sigma_m * options_.pose.landmark_extent_sigma_m) *
      Eigen::Matrix2d::Identity();
  if (co.max_offset_sigmas *
          loc::MaxSigma(loc::PointCovarianceInWorld(pose, pose_cov, pose.Inverse() * lm.point_in_world,
                                                    Eigen::Matrix2d::Zero()) +
                        lm_cov) >
      co.max_gate_m) {
    *failure = "pose too uncertain";
    return false;
  }
  // Pixel covariance of the prediction: pose and landmark uncertainty, and
  // the unknown height of the landmark.
  Eigen::Matrix<double, 2, 6> j;
  if (!PredictionJacobian(Projector{frame, z_rover}, pose, lm.point_in_world, c.z_world, &j)) return false;
  Eigen::Matrix<double, 6, 6> cov6 = Eigen::Matrix<double, 6, 6>::Zero();
  cov6.topLeftCorner<3, 3>() = pose_cov;
  cov6(3, 3) = cov6(4, 4) = lm_var;
  cov6(5, 5) = co.landmark_height_m * co.landmark_height_m;
  const Eigen::Matrix2d pix_cov = j * cov6 * j.transpose();
  const double au = co.window_sigmas * std::sqrt(pix_cov(0, 0));
  const double av = co.window_sigmas * std::sqrt(pix_cov(1, 1));
  if (au > co.max_window_px || av > co.max_window_px) {
    *failure = "pose too uncertain";
    return false;
  }
  const int hu = static_cast<int>(std::ceil(std::max(au, co.min_window_px)));
  const int hv = static_cast<int>(std::ceil(std::max(av, co.min_window_px)));
  const int th = to.template_half_px;
  std::vector<Spot> spots;
  if (!ContrastSpots(frame, c.pixel, pix_cov, hu, hv, th, co, &spots)) return false;
  // The rock measured is taken within this gate: the pose's position, the
  // landmark's σ and extent.
  const Eigen::Matrix2d gate_inv =
      (loc::PointCovarianceInWorld(pose, pose_cov, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Zero()) + lm_cov)
          .inverse();
  // The most contrasted spots (salient areas, apart from each other) are
  // the candidates; of those that are rocks within the gate, the nearest to
  // the landmark (Mahalanobis) is taken: in a rock field the most
  // contrasted rock of the window is often a neighbour.
  std::vector<Eigen::Vector2d> tried;
  *failure = "no contrasted area";
  double best_m2 = co.max_offset_sigmas * co.max_offset_sigmas;
  LandmarkMeasurement best;
  Eigen::Vector2d best_pixel;
  bool found = false;
  for (const Spot& s : spots) {
    if (static_cast<int>(tried.size()) >= co.candidates || s.contrast < co.min_contrast) break;
    bool near = false;
    for (const auto& t : tried) near |= (t - s.pixel).norm() < th;
    if (near) continue;
    tried.push_back(s.pixel);
    const LandmarkMeasurement m =
        MeasureLandmark(frame, s.pixel, options_.measure, to.tracking_sigma_px, to.min_range_m, to.max_range_m);
    if (!m.valid) {
      if (!found) *failure = "no disparity";
      continue;
    }
    if (!m.on_rock) {
      if (!found) *failure = "no rock at the contrasted areas";
      continue;
    }
    const Eigen::Vector2d off = pose * Eigen::Vector2d(m.point_in_level.head<2>()) - lm.point_in_world;
    const double m2 = off.dot(gate_inv * off);
    if (m2 > best_m2) {
      if (!found) *failure = "rock too far from the landmark";
      continue;
    }
    best_m2 = m2;
    best = m;
    best_pixel = s.pixel;
    found = true;
  }
  if (!found) return false;
  const Eigen::Matrix2d r_in = in.world_from_rover.rotation();
  const LandmarkMeasurement& m = best;
  auto f = std::make_unique<Feature>();
  f->landmark = c.landmark;
  f->from_operator = false;
  const Eigen::Vector2d pixel = SnapToRock(frame, m, best_pixel);
  f->anchor = MakeTemplate(frame.pyramid, pixel, m.depth_m, frame.frame, to);
  f->pixel = pixel;
  f->last_frame = frame.frame;
  f->zncc = 1;
  f->point_in_odom.head<2>() = in.world_from_rover * Eigen::Vector2d(m.point_in_level.head<2>());
  f->point_in_odom.z() = m.point_in_level.z() + z_rover;
  f->measurement_cov = r_in * m.covariance_xy * r_in.transpose();
  f->identity_cov = co.created_sigma_m * co.created_sigma_m * Eigen::Matrix2d::Identity();
  f->Observed(in);
  f->first_in_odom = f->point_in_odom.head<2>();
  f->distance_at_creation = in.distance_m;
  // A new feature replaces the memory of an earlier one of the landmark.
  features_.erase(std::remove_if(features_.begin(), features_.end(),
                                 [&](const std::unique_ptr<Feature>& o) { return o->lost && o->landmark == c.landmark; }),
                  features_.end());
  features_.push_back(std::move(f));
  landmarks_[c.landmark].paired = true;
  return true;
}

void TptLocalizer::Create(const loc::LocalizerInput& in, const TptFrame& frame) {
  const CreationOptions& co = options_.creation;
  if (!co.enabled) return;
  int active = 0;
  for (const auto& f : features_) active += f->lost ? 0 : 1;
  if (active >= co.max_features) return;
  Eigen::Matrix3d pose_cov;
  const Pose2 pose = BestPose(in, &pose_cov);
  const double z_rover = RoverHeight(pose);
  int made = 0;
  for (const CreationCandidate& c : CreationCandidates(pose, z_rover, frame)) {
    if (made >= co.max_new_per_frame || active >= co.max_features) break;
    ++stats_.creation_attempts;
    std::string failure;
    if (CreateFeature(in, frame, pose, pose_cov, z_rover, c, &failure)) {
      ++stats_.created;
      ++made;
      ++active;
    } else if (!failure.empty()) {
      ++stats_.creation_failures[failure];
    }
  }
}

loc::LocalizerEstimate TptLocalizer::Process(const loc::LocalizerInput& in) {
  ++stats_.frames;
  const std::shared_ptr<const TptFrame> frame = factory_.Frame(in.frame);
  if (!started_) {
    Start(in, *frame);
    started_ = true;
  } else {
    Track(in, *frame);
  }
  ForgetOldMemories(in.distance_m);
  loc::LocalizerEstimate e;
  e.frame = in.frame;
  if (!disabled_reason_.empty()) {
    e.reason = disabled_reason_;
    return e;
  }
  const int every = options_.pose.estimate_every_frames;
  if ((in.frame - first_frame_) % every == 0) {
    e = Estimate(in);
  } else if (has_fix_ && options_.pose.propagate) {
    Eigen::Matrix3d cov;
    e.world_from_rover = BestPose(in, &cov);
    e.covariance = cov;
    e.estimated = true;
    e.degraded = true;
    e.reason = "propagated: no estimate due at this frame";
    ++stats_.propagated;
  } else {
    e.reason = "no estimate due at this frame (every " + std::to_string(every) + " frames)";
  }
  Eigen::Matrix3d cov;
  last_rover_height_ = RoverHeight(BestPose(in, &cov));
  Create(in, *frame);
  return e;
}

// ---------------------------------------------------------------------------

TptFactory::TptFactory(const Dataset& dataset, const TptOptions& options)
    : dataset_(dataset), options_(options) {
  options_.Check();
  dtm_ = dataset_.LoadDtm();
  if (!options_.tie_points_file.empty()) {
    file_tie_points_ = ReadTiePoints(options_.tie_points_file);
    has_file_ = true;
    const int f = file_tie_points_.Frame();
    if (f >= dataset_.frame_count())
      throw Error(options_.tie_points_file + ": tie-points of frame " + std::to_string(f) +
                  ", but " + dataset_.dir() + " has " + std::to_string(dataset_.frame_count()) +
                  " frames");
  }
  frames_.resize(dataset_.frame_count());
  for (int i = 0; i < dataset_.frame_count(); ++i)
    frame_mutexes_.push_back(std::make_unique<std::mutex>());
}

std::shared_ptr<const TptFrame> TptFactory::Frame(int frame) const {
  if (frame < 0 || frame >= dataset_.frame_count())
    throw Error(dataset_.dir() + ": frame " + std::to_string(frame) + " out of range 0.." +
                std::to_string(dataset_.frame_count() - 1));
  std::lock_guard<std::mutex> lock(*frame_mutexes_[frame]);
  if (!frames_[frame])
    frames_[frame] = std::make_shared<const TptFrame>(LoadTptFrame(dataset_, frame, options_));
  return frames_[frame];
}

const OperatorCandidates& TptFactory::Candidates(int frame) const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = candidates_.find(frame);
    if (it != candidates_.end()) return *it->second;
  }
  auto c = std::make_shared<const OperatorCandidates>(
      FindOperatorCandidates(dataset_, frame, options_.operator_sim));
  std::lock_guard<std::mutex> lock(mutex_);
  return *candidates_.emplace(frame, c).first->second;
}

TiePointSet TptFactory::SimulateTiePoints(int frame, Rng& rng, const OperatorNoise& noise) const {
  return SimulateOperator(Candidates(frame), dataset_.ortho_info().georef.resolution_m,
                          options_.operator_sim, noise, rng);
}

std::unique_ptr<loc::Localizer> TptFactory::NewRun(int first_frame, Rng& rng) const {
  return NewTptRun(first_frame, rng,
                   {options_.operator_sim.feature_noise_px, options_.operator_sim.orbital_noise_px});
}

std::unique_ptr<loc::Localizer> TptFactory::NewRun(int first_frame, Rng& rng,
                                                   const loc::GroundNoise& noise) const {
  return NewTptRun(first_frame, rng, {noise.feature_noise_px, noise.orbital_noise_px});
}

std::unique_ptr<TptLocalizer> TptFactory::NewTptRun(int first_frame, Rng& rng,
                                                    const OperatorNoise& noise) const {
  if (has_file_) return NewRunWithTiePoints(first_frame, file_tie_points_);
  return NewRunWithTiePoints(first_frame, SimulateTiePoints(first_frame, rng, noise));
}

std::unique_ptr<TptLocalizer> TptFactory::NewRunWithTiePoints(int first_frame,
                                                              TiePointSet tie_points) const {
  return std::make_unique<TptLocalizer>(*this, first_frame, std::move(tie_points));
}

std::unique_ptr<loc::LocalizerFactory> MakeTptFactory(const Dataset& dataset,
                                                      const TptOptions& options) {
  return std::make_unique<TptFactory>(dataset, options);
}

}  // namespace alper::tpt
