#include "alper/localizers/cm/local_network.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "alper/core/error.h"

namespace alper::cm {

void OdometryDriftModel::Check() const {
  if (!(position_sigma_per_sqrt_m >= 0))
    throw Error("OdometryDriftModel: position_sigma_per_sqrt_m must be >= 0");
  if (!(systematic_per_m >= 0)) throw Error("OdometryDriftModel: systematic_per_m must be >= 0");
  if (!(heading_sigma_per_sqrt_m >= 0))
    throw Error("OdometryDriftModel: heading_sigma_per_sqrt_m must be >= 0");
}

void LocalNetworkOptions::Check() const {
  drift.Check();
  if (!(merge_gate_sigmas > 0)) throw Error("LocalNetworkOptions: merge_gate_sigmas must be > 0");
  if (!(merge_min_radius_m >= 0)) throw Error("LocalNetworkOptions: merge_min_radius_m must be >= 0");
  if (!(merge_max_radius_m >= merge_min_radius_m))
    throw Error("LocalNetworkOptions: merge_max_radius_m must be >= merge_min_radius_m");
  if (min_observations < 1) throw Error("LocalNetworkOptions: min_observations must be >= 1");
  if (!(unconfirmed_timeout_m > 0)) throw Error("LocalNetworkOptions: unconfirmed_timeout_m must be > 0");
  if (!(unconfirmed_timeout_steps >= 0))
    throw Error("LocalNetworkOptions: unconfirmed_timeout_steps must be >= 0");
  if (!(max_relative_sigma_m > 0)) throw Error("LocalNetworkOptions: max_relative_sigma_m must be > 0");
  if (max_landmarks < 3) throw Error("LocalNetworkOptions: max_landmarks must be >= 3");
  if (!(fragment_radius_m >= 0)) throw Error("LocalNetworkOptions: fragment_radius_m must be >= 0");
  if (correction_min_pairs < 2) throw Error("LocalNetworkOptions: correction_min_pairs must be >= 2");
}

namespace {

// The systematic part of the variance (m^2 per axis) between two instants
// `ds` metres of driving apart, for a point `lever2` (m^2) from the rover.
double SystematicVariance(double per_m, double scale, double heading_rate, double ds, double lever2) {
  const double shift = (per_m + scale) * ds + 0.5 * heading_rate * ds * ds;
  const double turn = heading_rate * ds;
  return shift * shift + turn * turn * lever2;
}

// The variance (m^2 per axis) of landmark `l` relative to a rover at `rover`
// whose clocks read (clock_var, clock_heading_var) at `odometer_m`: its
// measurement, the random walks since it was seen, and the systematic
// drift over the distance driven since (SystematicVariance).
double RoverVarianceOf(const LocalLandmark& l, const Eigen::Vector2d& rover, double clock_var,
                       double clock_heading_var, double odometer_m, double per_m, double scale,
                       double heading_rate) {
  const double lever2 = (l.point_in_odom - rover).squaredNorm();
  return l.measurement_var + (clock_var - l.clock_var) +
         SystematicVariance(per_m, scale, heading_rate, odometer_m - l.odometer_m, lever2) +
         (clock_heading_var - l.clock_heading_var) * lever2;
}

}  // namespace

double LocalConstellation::PairVariance(int i, int j) const {
  const LocalLandmark &a = landmarks[i], &b = landmarks[j];
  const LocalLandmark& later = a.odometer_m >= b.odometer_m ? a : b;
  const double ds = std::abs(a.odometer_m - b.odometer_m);
  const double lever2 = later.lever_m * later.lever_m;
  return a.measurement_var + b.measurement_var + std::abs(a.clock_var - b.clock_var) +
         SystematicVariance(systematic_per_m, scale_sigma, heading_rate_sigma, ds, lever2) +
         std::abs(a.clock_heading_var - b.clock_heading_var) * lever2;
}

double LocalConstellation::RoverVariance(int i) const {
  return RoverVarianceOf(landmarks[i], odom_from_rover.translation(), clock_var, clock_heading_var, odometer_m,
                         systematic_per_m, scale_sigma, heading_rate_sigma);
}

double LocalConstellation::RoverVarianceWithoutDrift(int i) const {
  return RoverVarianceOf(landmarks[i], odom_from_rover.translation(), clock_var, clock_heading_var, odometer_m,
                         systematic_per_m, 0, 0);
}

LocalNetwork::LocalNetwork(const LocalNetworkOptions& options) : options_(options) { options_.Check(); }

void LocalNetwork::Clear() {
  landmarks_.clear();
  started_ = false;
  clock_var_ = clock_heading_var_ = odometer_m_ = 0;
  last_odometry_ = {};
  path_.clear();
}

double LocalNetwork::RoverVariance(const LocalLandmark& l) const {
  return RoverVarianceOf(l, odom_from_rover_.translation(), clock_var_, clock_heading_var_, odometer_m_,
                         options_.drift.systematic_per_m, last_odometry_.scale_sigma,
                         last_odometry_.heading_rate_sigma);
}

namespace {

// Candidates of one frame closer than `radius` (single linkage) fused into
// one: the blobs the extraction split one rock into. Area-weighted centroid,
// extent of the union, highest top, summed area; the uncertainty is the
// weighted mean of the parts' (their errors are not independent).
std::vector<RockCandidate> FuseFragments(const std::vector<RockCandidate>& in, double radius) {
  const size_t n = in.size();
  if (radius <= 0 || n < 2) return in;
  std::vector<int> group(n);
  for (size_t i = 0; i < n; ++i) group[i] = static_cast<int>(i);
  auto root = [&](int i) {
    while (group[i] != i) i = group[i] = group[group[i]];
    return i;
  };
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if ((in[i].point_in_level - in[j].point_in_level).squaredNorm() <= radius * radius)
        group[root(static_cast<int>(j))] = root(static_cast<int>(i));
  std::vector<RockCandidate> out;
  std::vector<int> slot(n, -1);
  std::vector<double> weight;
  for (size_t i = 0; i < n; ++i) {
    const int r = root(static_cast<int>(i));
    const RockCandidate& c = in[i];
    const double w = c.area_m2 > 0 ? c.area_m2 : 1e-3;
    if (slot[r] < 0) {
      slot[r] = static_cast<int>(out.size());
      out.push_back(c);
      weight.push_back(w);
      continue;
    }
    RockCandidate& f = out[slot[r]];
    double& wf = weight[slot[r]];
    double extent = std::max(f.diameter_m, c.diameter_m);
    for (size_t k = 0; k < i; ++k)
      if (root(static_cast<int>(k)) == r)
        extent = std::max(extent, (in[k].point_in_level - c.point_in_level).norm() + 0.5 * (in[k].diameter_m + c.diameter_m));
    f.point_in_level = (wf * f.point_in_level + w * c.point_in_level) / (wf + w);
    f.sigma_m = (wf * f.sigma_m + w * c.sigma_m) / (wf + w);
    f.noise_sigma_m = (wf * f.noise_sigma_m + w * c.noise_sigma_m) / (wf + w);
    f.range_m = (wf * f.range_m + w * c.range_m) / (wf + w);
    f.diameter_m = extent;
    f.height_m = std::max(f.height_m, c.height_m);
    f.area_m2 += c.area_m2;
    f.elongation = std::max(f.elongation, c.elongation);
    wf += w;
  }
  return out;
}

}  // namespace

void LocalNetwork::Update(const Pose2& odom_from_rover, const Eigen::Matrix3d& input_cov, double odometer_m,
                          const std::vector<RockCandidate>& candidates, LocalNetworkUpdateReport* report) {
  loc::LocalizerInput in;
  in.world_from_rover = odom_from_rover;
  in.covariance = input_cov;
  in.distance_m = odometer_m;
  Update(in, candidates, report);
}

// The clocks advanced by this step's growth: the input's odometry error
// model where known, else the drift options (and the input covariance's
// growth with use_input_covariance).
void LocalNetwork::AdvanceClocks(const loc::LocalizerInput& input) {
  const Pose2& odom_from_rover = input.world_from_rover;
  const Eigen::Matrix3d& input_cov = input.covariance;
  const double odometer_m = input.distance_m;
  const loc::OdometryErrorModel& odo = input.odometry;
  const auto& d = options_.drift;
  if (started_) {
    const double ds = std::max(0.0, odometer_m - odometer_m_);
    longest_step_m_ = std::max(longest_step_m_, ds);
    double dv = d.position_sigma_per_sqrt_m * d.position_sigma_per_sqrt_m * ds;
    double dw = d.heading_sigma_per_sqrt_m * d.heading_sigma_per_sqrt_m * ds;
    if (odo.known) {
      // The random walks as the input accumulated them; the systematic
      // drift enters through its rates (SystematicVariance).
      if (last_odometry_.known) {
        dv = std::max(dv, odo.random_var_xy - last_odometry_.random_var_xy);
        dw = std::max(dw, odo.random_var_yaw - last_odometry_.random_var_yaw);
      }
    } else if (d.use_input_covariance && input_cov.allFinite()) {
      // The growth of the input position covariance, less what the heading
      // uncertainty explains (a rotation of the whole odometry frame, which
      // matching estimates, not a relative error): what propagating the
      // previous covariance through this step adds. When the provider does not
      // propagate the heading (growth below half that part, e.g.
      // campaign/noise.cpp's diagonal random walk), its growth is taken as it is.
      const Eigen::Vector2d step = odom_from_rover.translation() - odom_from_rover_.translation();
      Eigen::Matrix3d j = Eigen::Matrix3d::Identity();
      j(0, 2) = -step.y();
      j(1, 2) = step.x();
      const Eigen::Matrix3d propagated = j * last_input_cov_ * j.transpose();
      const double grown = 0.5 * ((input_cov(0, 0) + input_cov(1, 1)) - (last_input_cov_(0, 0) + last_input_cov_(1, 1)));
      const double lever = 0.5 * ((propagated(0, 0) + propagated(1, 1)) - (last_input_cov_(0, 0) + last_input_cov_(1, 1)));
      dv = std::max(dv, grown >= 0.5 * lever ? grown - lever : grown);
      dw = std::max(dw, input_cov(2, 2) - last_input_cov_(2, 2));
    }
    clock_var_ += dv;
    clock_heading_var_ += dw;
    step_var_ = dv;
    step_heading_var_ = dw;
  } else {
    step_var_ = step_heading_var_ = 0;
  }
  started_ = true;
  odometer_m_ = std::max(odometer_m_, odometer_m);
  if (input_cov.allFinite()) last_input_cov_ = input_cov;
  last_odometry_ = odo;
  odom_from_rover_ = odom_from_rover;
  if (odo.known && (odo.scale_sigma > 0 || odo.heading_rate_sigma > 0)) path_.push_back({odometer_m_, odom_from_rover});
}

// Candidates (cand_pts: in O) gated against the existing landmarks; greedy
// one-to-one by Mahalanobis distance. The candidates paired are marked in
// *cand_used.
std::vector<LocalNetwork::Pair> LocalNetwork::Associate(const std::vector<RockCandidate>& candidates,
                                                        const std::vector<Eigen::Vector2d>& cand_pts,
                                                        std::vector<char>* cand_used) const {
  std::vector<Pair> pairs;
  for (size_t c = 0; c < candidates.size(); ++c) {
    for (size_t l = 0; l < landmarks_.size(); ++l) {
      const double var = RoverVariance(landmarks_[l]) + candidates[c].sigma_m * candidates[c].sigma_m;
      const double dist2 = (cand_pts[c] - landmarks_[l].point_in_odom).squaredNorm();
      const double gate = std::clamp(options_.merge_gate_sigmas * std::sqrt(var), options_.merge_min_radius_m,
                                     options_.merge_max_radius_m);
      if (dist2 <= gate * gate) pairs.push_back({dist2 / var, static_cast<int>(c), static_cast<int>(l)});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
    return a.m2 < b.m2 || (a.m2 == b.m2 && (a.cand < b.cand || (a.cand == b.cand && a.lm < b.lm)));
  });
  cand_used->assign(candidates.size(), 0);
  std::vector<char> lm_used(landmarks_.size(), 0);
  std::vector<Pair> chosen;
  for (const auto& p : pairs) {
    if ((*cand_used)[p.cand] || lm_used[p.lm]) continue;
    (*cand_used)[p.cand] = lm_used[p.lm] = 1;
    chosen.push_back(p);
  }
  return chosen;
}

// Each pair's landmark takes its candidate (inverse-variance weighted, the
// clocks restamped); each candidate not used becomes a landmark.
void LocalNetwork::MergeAndCreate(const std::vector<RockCandidate>& candidates,
                                  const std::vector<Eigen::Vector2d>& cand_pts, const std::vector<Pair>& chosen,
                                  const std::vector<char>& cand_used, LocalNetworkUpdateReport* rep) {
  for (const auto& p : chosen) {
    LocalLandmark& l = landmarks_[p.lm];
    const RockCandidate& c = candidates[p.cand];
    const double v_old = RoverVariance(l), v_new = c.sigma_m * c.sigma_m;
    const double w_old = 1.0 / v_old, w_new = 1.0 / v_new;
    l.point_in_odom = (w_old * l.point_in_odom + w_new * cand_pts[p.cand]) / (w_old + w_new);
    l.measurement_var = 1.0 / (w_old + w_new);
    l.clock_var = clock_var_;
    l.clock_heading_var = clock_heading_var_;
    l.odometer_m = odometer_m_;
    l.lever_m = c.range_m;
    l.diameter_m = (l.diameter_m * l.observations + c.diameter_m) / (l.observations + 1);
    l.height_m = (l.height_m * l.observations + c.height_m) / (l.observations + 1);
    ++l.observations;
    ++rep->merged;
  }
  for (size_t c = 0; c < candidates.size(); ++c) {
    if (cand_used[c]) continue;
    LocalLandmark l;
    l.id = next_id_++;
    l.point_in_odom = cand_pts[c];
    l.measurement_var = candidates[c].sigma_m * candidates[c].sigma_m;
    l.clock_var = clock_var_;
    l.clock_heading_var = clock_heading_var_;
    l.odometer_m = l.first_odometer_m = odometer_m_;
    l.lever_m = candidates[c].range_m;
    l.observations = 1;
    l.diameter_m = candidates[c].diameter_m;
    l.height_m = candidates[c].height_m;
    landmarks_.push_back(l);
    ++rep->created;
  }
}

// Landmarks closer than the fragment radius are one rock (seen as different
// fragments from different places): merged, inverse-variance weighted
// relative to the rover, keeping the older id.
void LocalNetwork::FuseNearby(LocalNetworkUpdateReport* rep) {
  if (!(options_.fragment_radius_m > 0)) return;
  const double r2 = options_.fragment_radius_m * options_.fragment_radius_m;
  for (size_t a = 0; a < landmarks_.size(); ++a)
    for (size_t b = a + 1; b < landmarks_.size();) {
      LocalLandmark &la = landmarks_[a], &lb = landmarks_[b];
      if ((la.point_in_odom - lb.point_in_odom).squaredNorm() > r2) {
        ++b;
        continue;
      }
      const double va = RoverVariance(la), vb = RoverVariance(lb);
      const LocalLandmark& recent = la.odometer_m >= lb.odometer_m ? la : lb;
      LocalLandmark m = la;
      m.point_in_odom = (la.point_in_odom / va + lb.point_in_odom / vb) / (1 / va + 1 / vb);
      m.measurement_var = 1 / (1 / va + 1 / vb);
      m.clock_var = clock_var_;
      m.clock_heading_var = clock_heading_var_;
      m.odometer_m = odometer_m_;
      m.lever_m = recent.lever_m;
      m.first_odometer_m = std::min(la.first_odometer_m, lb.first_odometer_m);
      m.observations = la.observations + lb.observations;
      m.diameter_m = std::max(la.diameter_m, lb.diameter_m);
      m.height_m = std::max(la.height_m, lb.height_m);
      // A landmark confirmed through a merge is not a new one if either was used.
      m.counted = la.counted || lb.counted;
      la = m;
      landmarks_.erase(landmarks_.begin() + b);
      ++rep->removed;
    }
}

// Removal: unconfirmed and not seen again; too uncertain; too many (the
// least recently seen first).
void LocalNetwork::Prune(LocalNetworkUpdateReport* rep) {
  const double max_var = options_.max_relative_sigma_m * options_.max_relative_sigma_m;
  const double timeout_m =
      std::max(options_.unconfirmed_timeout_m, options_.unconfirmed_timeout_steps * longest_step_m_);
  const size_t before = landmarks_.size();
  landmarks_.erase(std::remove_if(landmarks_.begin(), landmarks_.end(),
                                  [&](const LocalLandmark& l) {
                                    if (l.observations < options_.min_observations &&
                                        odometer_m_ - l.odometer_m > timeout_m)
                                      return true;
                                    return RoverVariance(l) > max_var;
                                  }),
                   landmarks_.end());
  if (landmarks_.size() > static_cast<size_t>(options_.max_landmarks)) {
    std::stable_sort(landmarks_.begin(), landmarks_.end(),
                     [](const LocalLandmark& a, const LocalLandmark& b) { return a.odometer_m > b.odometer_m; });
    landmarks_.resize(options_.max_landmarks);
    std::sort(landmarks_.begin(), landmarks_.end(),
              [](const LocalLandmark& a, const LocalLandmark& b) { return a.id < b.id; });
  }
  rep->removed += static_cast<int>(before - landmarks_.size());
}

void LocalNetwork::Update(const loc::LocalizerInput& input, const std::vector<RockCandidate>& raw_candidates,
                          LocalNetworkUpdateReport* report) {
  const Pose2& odom_from_rover = input.world_from_rover;
  const double odometer_m = input.distance_m;
  const loc::OdometryErrorModel& odo = input.odometry;
  if (odo.known && !(std::isfinite(odo.random_var_xy) && std::isfinite(odo.random_var_yaw) &&
                     odo.scale_sigma >= 0 && odo.heading_rate_sigma >= 0 && std::isfinite(odo.scale_sigma) &&
                     std::isfinite(odo.heading_rate_sigma)))
    throw Error("LocalNetwork::Update: the input's odometry error model is not finite and >= 0");
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t c = 0; c < raw_candidates.size(); ++c)
    if (!raw_candidates[c].point_in_level.allFinite() || !(raw_candidates[c].sigma_m > 0))
      throw Error("LocalNetwork::Update: candidate " + std::to_string(c) + " has a non-finite position or sigma");
  const std::vector<RockCandidate> candidates = FuseFragments(raw_candidates, options_.fragment_radius_m);
  if (!std::isfinite(odometer_m) || !std::isfinite(odom_from_rover.x) || !std::isfinite(odom_from_rover.y) ||
      !std::isfinite(odom_from_rover.yaw))
    throw Error("LocalNetwork::Update: non-finite input pose or odometer");
  LocalNetworkUpdateReport rep;
  rep.candidates = static_cast<int>(raw_candidates.size());
  AdvanceClocks(input);
  std::vector<Eigen::Vector2d> cand_pts(candidates.size());
  for (size_t c = 0; c < candidates.size(); ++c) cand_pts[c] = odom_from_rover * candidates[c].point_in_level;
  std::vector<char> cand_used;
  std::vector<Pair> chosen = Associate(candidates, cand_pts, &cand_used);
  if (options_.correct_steps) CorrectStep(candidates, cand_pts, &chosen, &cand_used, &rep);
  MergeAndCreate(candidates, cand_pts, chosen, cand_used, &rep);
  FuseNearby(&rep);
  Prune(&rep);
  rep.landmarks = static_cast<int>(landmarks_.size());
  rep.confirmed = NumConfirmed();
  rep.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (report) *report = rep;
}

void LocalNetwork::CorrectStep(const std::vector<RockCandidate>& candidates, const std::vector<Eigen::Vector2d>& cand_pts,
                               std::vector<Pair>* chosen, std::vector<char>* cand_used,
                               LocalNetworkUpdateReport* rep) {
  if (static_cast<int>(chosen->size()) < options_.correction_min_pairs || !(step_var_ > 0)) return;
  const Eigen::Vector2d rover = odom_from_rover_.translation();
  // The step's error (dx, dy, dyaw about the rover) as weighted least
  // squares of the re-observations' offsets, under the step's predicted
  // growth as its prior; twice, the second time without the pairs beyond
  // 3 sigmas of the first solution (a wrong association).
  // A re-observation's variance: the landmark's relative to the previous
  // pose (without this step's growth, which the prior carries) and the
  // candidate's.
  auto variance = [&](const Pair& p) {
    const LocalLandmark& l = landmarks_[p.lm];
    return std::max(l.measurement_var, RoverVariance(l) - step_var_) +
           candidates[p.cand].sigma_m * candidates[p.cand].sigma_m;
  };
  auto lever = [&](const Pair& p) { return Eigen::Vector2d(cand_pts[p.cand] - rover); };
  auto solve = [&](const std::vector<Pair>& use, Eigen::Vector3d* x, Eigen::Matrix3d* cov) {
    Eigen::Matrix3d a = Eigen::Vector3d(1 / step_var_, 1 / step_var_, 1 / std::max(step_heading_var_, 1e-12))
                            .asDiagonal();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (const auto& p : use) {
      const double var = variance(p);
      const Eigen::Vector2d e = lever(p);
      Eigen::Matrix<double, 2, 3> j;
      j << 1, 0, -e.y(), 0, 1, e.x();
      a += j.transpose() * j / var;
      b += j.transpose() * (landmarks_[p.lm].point_in_odom - cand_pts[p.cand]) / var;
    }
    *cov = a.inverse();
    *x = *cov * b;
  };
  Eigen::Vector3d x;
  Eigen::Matrix3d cov;
  solve(*chosen, &x, &cov);
  std::vector<Pair> kept;
  for (const auto& p : *chosen) {
    const Eigen::Vector2d e = lever(p);
    const Eigen::Vector2d moved = cand_pts[p.cand] + x.head<2>() + x.z() * Eigen::Vector2d(-e.y(), e.x());
    if ((moved - landmarks_[p.lm].point_in_odom).squaredNorm() / variance(p) <= 2 * 9.0)  // 3 sigmas per axis
      kept.push_back(p);
    else
      (*cand_used)[p.cand] = 0;  // a new landmark, then
  }
  if (static_cast<int>(kept.size()) < options_.correction_min_pairs) {
    for (const auto& p : *chosen) (*cand_used)[p.cand] = 1;  // uncorrected: every association stands
    return;
  }
  if (kept.size() < chosen->size()) {
    *chosen = kept;
    solve(*chosen, &x, &cov);
  }
  // The map moves by the inverse of the step's error about the rover (the
  // input pose stays the rover's): every landmark and the path.
  const Pose2 about(rover.x(), rover.y(), 0);
  const Pose2 fix = about * Pose2(x.x(), x.y(), x.z()) * about.Inverse();
  const Pose2 inv = fix.Inverse();
  for (auto& l : landmarks_) l.point_in_odom = inv * l.point_in_odom;
  for (auto& p : path_)
    if (&p != &path_.back()) p.second = inv * p.second;
  clock_var_ += std::max(0.0, 0.5 * (cov(0, 0) + cov(1, 1))) - step_var_;
  clock_heading_var_ += std::max(0.0, cov(2, 2)) - step_heading_var_;
  step_var_ = 0.5 * (cov(0, 0) + cov(1, 1));
  step_heading_var_ = cov(2, 2);
  rep->corrected = true;
  rep->correction_m = x.head<2>().norm();
}

int LocalNetwork::NumConfirmed() const {
  int n = 0;
  for (const auto& l : landmarks_) n += l.observations >= options_.min_observations;
  return n;
}

int LocalNetwork::NumNewConfirmed() const {
  int n = 0;
  for (const auto& l : landmarks_) n += l.observations >= options_.min_observations && !l.counted;
  return n;
}

void LocalNetwork::MarkUsed() {
  for (auto& l : landmarks_)
    if (l.observations >= options_.min_observations) l.counted = true;
}

LocalConstellation LocalNetwork::Constellation() const {
  LocalConstellation c;
  c.odom_from_rover = odom_from_rover_;
  c.clock_var = clock_var_;
  c.clock_heading_var = clock_heading_var_;
  c.odometer_m = odometer_m_;
  c.systematic_per_m = options_.drift.systematic_per_m;
  c.scale_sigma = last_odometry_.scale_sigma;
  c.heading_rate_sigma = last_odometry_.heading_rate_sigma;
  for (const auto& l : landmarks_)
    if (l.observations >= options_.min_observations) {
      c.points.push_back(l.point_in_odom);
      c.landmarks.push_back(l);
    }
  if (!c.HasDrift() || path_.empty()) return c;
  // Each landmark relative to its last observation's pose, carried to the
  // current pose along the path re-integrated backwards with the steps
  // corrected (length x (1 - s), turn - w x length), differentiated
  // numerically at s = w = 0 (the drift is small and the model nearly
  // linear there).
  const double ds = 1e-3, dw = 1e-4;
  auto corrected_poses = [&](double scale, double rate) {
    std::vector<Pose2> out(path_.size());
    out.back() = path_.back().second;
    for (size_t k = path_.size() - 1; k-- > 0;) {
      const Pose2 step = path_[k].second.Inverse() * path_[k + 1].second;
      const double length = std::hypot(step.x, step.y);
      const Pose2 fixed((1 - scale) * step.x, (1 - scale) * step.y, step.yaw - rate * length);
      out[k] = out[k + 1] * fixed.Inverse();
    }
    return out;
  };
  const std::vector<Pose2> by_scale = corrected_poses(ds, 0), by_rate = corrected_poses(0, dw);
  c.drift_jacobian.resize(c.size());
  for (size_t i = 0; i < c.size(); ++i) {
    // The last path entry at or before the landmark's last observation.
    size_t e = std::upper_bound(path_.begin(), path_.end(), c.landmarks[i].odometer_m,
                                [](double d, const std::pair<double, Pose2>& p) { return d < p.first; }) -
               path_.begin();
    e = e > 0 ? e - 1 : 0;
    const Eigen::Vector2d in_e = path_[e].second.Inverse() * c.points[i];
    c.drift_jacobian[i].col(0) = (by_scale[e] * in_e - c.points[i]) / ds;
    c.drift_jacobian[i].col(1) = (by_rate[e] * in_e - c.points[i]) / dw;
  }
  return c;
}

}  // namespace alper::cm
