#include "alper/localizers/cm/constellation_matching.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/LU>

#include "alper/core/error.h"
#include "alper/localizers/common/uncertainty.h"

namespace alper::cm {
namespace {

using Clock = std::chrono::steady_clock;

std::string Fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}

struct LocalTriangle {
  std::array<int, 3> v;      // counter-clockwise local indices
  std::array<double, 3> s;   // |v0v1|, |v1v2|, |v2v0|
  std::array<double, 3> tol; // side tolerances (m)
  double priority;
};

struct Hypothesis {
  Pose2 world_from_odom;
  Eigen::Vector2d rover = Eigen::Vector2d::Zero();
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  // of the local network, in the world
  double yaw = 0;
  double score = -1;
  int extra = 0;
  std::array<int, 3> tri_local{}, tri_orbital{};
};

}  // namespace

void ConstellationMatchingOptions::Check() const {
  auto req = [](bool ok, const std::string& what) {
    if (!ok) throw Error("ConstellationMatchingOptions: " + what);
  };
  req(min_landmarks >= 3, "min_landmarks must be >= 3");
  index.Check();
  req(max_local_triangles >= 1, "max_local_triangles must be >= 1");
  req(max_hypotheses >= 1, "max_hypotheses must be >= 1");
  req(budget_density_m2 >= 0, "budget_density_m2 must be >= 0");
  req(side_tolerance_sigmas > 0, "side_tolerance_sigmas must be > 0");
  req(window_sigmas > 0, "window_sigmas must be > 0");
  req(min_window_radius_m > 0, "min_window_radius_m must be > 0");
  req(min_window_yaw_deg > 0, "min_window_yaw_deg must be > 0");
  req(gate_sigmas > 0, "gate_sigmas must be > 0");
  req(inlier_prior > 0 && inlier_prior < 1, "inlier_prior must be in (0, 1)");
  req(min_score >= 0, "min_score must be >= 0");
  req(min_extra_inliers >= 0, "min_extra_inliers must be >= 0");
  req(ambiguity_margin >= 0, "ambiguity_margin must be >= 0");
  req(ambiguity_margin_per_log_hypothesis >= 0, "ambiguity_margin_per_log_hypothesis must be >= 0");
  req(min_score_per_log_hypothesis >= 0, "min_score_per_log_hypothesis must be >= 0");
  req(index_margin_m >= 0, "index_margin_m must be >= 0");
  req(distinct_m > 0, "distinct_m must be > 0");
  req(distinct_yaw_deg > 0, "distinct_yaw_deg must be > 0");
  req(early_stop_score > 0, "early_stop_score must be > 0");
  req(whole_search_min_hypotheses >= 0, "whole_search_min_hypotheses must be >= 0");
  req(null_searches >= 0, "null_searches must be >= 0");
  req(null_margin >= 0, "null_margin must be >= 0");
  fit.Check();
}

namespace {

// PriorTermLowerBound, inlined into the hypothesis loop.
[[gnu::always_inline]] inline double PriorLower(const Eigen::Matrix3d& h_inv, const Eigen::Vector2d& dt, double ct,
                                                double st) {
  // The yaw y has the sign of st, and 2 (1 - ct) <= y^2 <= pi^2 (1 - ct) / 2
  // for |y| <= pi (1 - cos y <= y^2 / 2, and cos y <= 1 - 2 y^2 / pi^2); the
  // term is a quadratic in y, least at its vertex clamped to that interval.
  const double q = h_inv(0, 0) * dt.x() * dt.x() + 2 * h_inv(0, 1) * dt.x() * dt.y() + h_inv(1, 1) * dt.y() * dt.y();
  const double b = h_inv(0, 2) * dt.x() + h_inv(1, 2) * dt.y(), a = h_inv(2, 2);
  const double om = std::max(0.0, 1 - ct);
  const double ylo = std::sqrt(2 * om), yhi = M_PI * std::sqrt(0.5 * om);
  auto least = [&](double lo, double hi) {
    const double y = std::clamp(-b / a, lo, hi);
    return 0.5 * (q + 2 * b * y + a * y * y);
  };
  const double l = st > 0 ? least(ylo, yhi) : st < 0 ? least(-yhi, -ylo) : std::min(least(ylo, yhi), least(-yhi, -ylo));
  return l - 1e-9 * (1 + std::abs(l));  // the rounding of ct and of the sums
}

}  // namespace

double PriorTermLowerBound(const Eigen::Matrix3d& h_inv, const Eigen::Vector2d& dt, double ct, double st) {
  return PriorLower(h_inv, dt, ct, st);
}

namespace {

// Per triangle (the variances depend on it, not on the orbital triplet):
// each local landmark's residual variance, gate radius and best possible
// score term, for scoring and pruning the triangle's hypotheses.
struct Gates {
  std::vector<double> var, radius, upper;  // upper: the term at distance 0
  std::vector<double> tail;                // tail[m] = sum of upper[m..n-1]
  std::array<int, 3> skip{-1, -1, -1};
  // The landmarks by what a miss costs against their best term, most
  // first, and the sums of the best terms from each on (ScoreBounded).
  std::vector<int> order;
  std::vector<double> order_tail;
  bool ordered = false;
};

// A local triangle's mean side variance (plus the orbital one), centroid
// and squared radius: what its transform's uncertainty depends on.
struct TriangleGeometry {
  double var = 0, r2 = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
};

// What the hypotheses of one local triangle share (Matcher::Visit).
struct TriangleSearch {
  const LocalTriangle* tri = nullptr;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  std::array<Eigen::Vector2d, 3> src, arm;  // vertices, and about their centroid
  Eigen::Matrix2d hp_xy_inv = Eigen::Matrix2d::Identity();
  Eigen::Matrix3d hp_inv = Eigen::Matrix3d::Identity();
  double yaw_gate = 0, cos_gate = 0, window2 = 0;
  double window_r[3] = {0, 0, 0};
};

// A hypothesis refined by weighted least squares on its matches
// (Matcher::Refine).
struct Refined {
  Hypothesis h;                              // at the refined pose when `ok`
  bool ok = false;
  std::string message;                       // why not, when !ok
  loc::Rigid2dFit fit;
  std::vector<std::pair<int, int>> matches;  // of the last pass
  std::vector<std::pair<int, int>> matches_prev;  // of the pass before (the drift's)
  Eigen::Vector2d drift = Eigen::Vector2d::Zero();  // estimated (scale, heading rad/m)
  // The refined score with each match scored by its leave-one-out residual
  // (rescore_refined; else the triangle score).
  double loo_score = -std::numeric_limits<double>::infinity();
};

// One search and decision; with `memory`, an incremental one (the triangles
// with a new landmark, and the carried hypotheses). Its phases, in the
// order Run() calls them: the search window and region, the local
// triangles, the incremental plan, the search, the memory for the next
// attempt, the refinement of the best distinct hypotheses and the decision.
class Matcher {
 public:
  Matcher(const LocalConstellation& local, const OrbitalNetwork& orbital, TripletIndex* index,
          const Eigen::Matrix3d& input_cov, const ConstellationMatchingOptions& o, MatchMemory* memory)
      : local_(local), orbital_(orbital), index_(index), input_cov_(input_cov), o_(o), memory_(memory),
        n_(static_cast<int>(local.size())), terms_(n_), found_(n_), took_(n_) {}

  bool Run(ConstellationMatchingReport* report_out);

 private:
  bool Finish(bool ok, const std::string& message);
  // Phases.
  bool SetWindow();
  void SetRegion();
  bool ListTriangles();
  void PlanIncremental();
  void SearchAll();
  void SearchTriangle(const LocalTriangle& tri, const std::array<int, 3>* triplet);
  void Visit(const TriangleSearch& ts, int v0, int v1, int v2);
  void Remember();
  void Refine(const Hypothesis& h, Refined* r);
  bool Decide();
  // Triangles and scoring.
  bool MakeTriangle(int i, int j, int k, double dij, LocalTriangle* t) const;
  TriangleGeometry Geometry(const std::array<int, 3>& v) const;
  // A counterpart at squared distance d2 under variance var against "placed
  // at random": the likelihood ratio N(d; var) / density, and landmark m's
  // score term for it.
  double ChanceRatio(double d2, double var) const { return std::exp(-0.5 * d2 / var) / (2 * M_PI * var * density_); }
  double Term(int m, double ratio) const { return std::log(1 - p_in_[m] + p_in_[m] * ratio); }
  void MakeGates(const std::array<int, 3>& tri_l, double tri_var, const Eigen::Vector2d& tri_c, double tri_r2,
                 Gates* g) const;
  int Counterpart(int m, const Eigen::Vector2d& t, double ct, double st, const Gates& g, double* d2) const;
  double Score(const Eigen::Vector2d& t, double ct, double st, const std::array<int, 3>& tri_o, const Gates& g,
               double cutoff, int* extra, std::vector<std::pair<int, int>>* matches);
  double ScoreBounded(const Eigen::Vector2d& t, double ct, double st, const std::array<int, 3>& tri_o, Gates& g,
                      double cutoff, int* extra);
  double ScorePose(const Pose2& t, const std::array<int, 3>& tri_o, const Gates& g, int* extra,
                   std::vector<std::pair<int, int>>* matches) {
    return Score(t.translation(), std::cos(t.yaw), std::sin(t.yaw), tri_o, g, -std::numeric_limits<double>::infinity(),
                 extra, matches);
  }
  // Hypotheses.
  bool Distinct(const Hypothesis& a, const Hypothesis& b) const;
  void InsertInto(std::vector<Hypothesis>& list, size_t keep, const Hypothesis& h) const;
  void Insert(const Hypothesis& h);

  const LocalConstellation& local_;
  const OrbitalNetwork& orbital_;
  TripletIndex* index_;
  const Eigen::Matrix3d& input_cov_;
  const ConstellationMatchingOptions& o_;
  MatchMemory* memory_;
  const int n_;
  Clock::time_point t0_;
  ConstellationMatchingReport rep_;
  ConstellationMatchingReport* report_out_ = nullptr;

  // The search window (SetWindow) and region (SetRegion).
  Eigen::Vector2d c_ = Eigen::Vector2d::Zero();  // the rover, in O: the pivot
  Eigen::Matrix3d prior_ = Eigen::Matrix3d::Zero();
  double sigma_yaw_ = 0, orb_var_ = 0;
  std::vector<double> rover_var_, window_r_;
  Eigen::Vector2d centre_ = Eigen::Vector2d::Zero();
  double density_ = 0;
  int budget_ = 0;
  // The points and variances that scoring reads: the network's, or during a
  // refinement under a stated odometry drift its drift-corrected ones.
  const std::vector<Eigen::Vector2d>* pts_ = nullptr;
  const std::vector<double>* var_of_ = nullptr;

  // Local triangles (ListTriangles) and the incremental plan.
  std::vector<double> pair_var_, conf_, p_in_, log_miss_;
  double cos_min_ = 0, min_side_ = 0, max_side_ = 0;
  std::vector<LocalTriangle> tris_;
  size_t max_tris_ = 0, full_search_ = 0;
  bool new_only_ = false;
  std::vector<std::pair<LocalTriangle, std::array<int, 3>>> carried_;

  // Hypotheses.
  std::vector<Hypothesis> top_;  // mutually distinct, best first
  static constexpr size_t kTop = 6;
  // The best hypotheses scored to the end, by score then in the order
  // scored (incremental: carried to the next attempt).
  std::vector<Hypothesis> best_scored_;
  static constexpr size_t kCarry = 32;
  double spread_ = 0, distinct_yaw_ = 0;
  double prune_margin_ = 0;
  Gates gates_;
  bool budget_spent_ = false;
  // What the thresholds will count, as far as known (see
  // counted_hypotheses): the earlier attempts' share, and the hypotheses
  // scored from rep_.hypotheses == counted_from_ on (not the carried ones).
  double counted_memory_ = 0;
  int counted_from_ = 0;
  double floor_counted_ = -1, floor_score_ = 0;

  // The refinement (Decide, Refine): the fit's options, and under a stated
  // odometry drift the variances without it, its prior information and
  // the drift-corrected points.
  loc::Rigid2dFitOptions fit_options_;
  bool drift_ = false;
  std::vector<double> var_no_drift_, corrected_var_;
  std::vector<Eigen::Vector2d> corrected_;
  Eigen::Matrix2d drift_info_ = Eigen::Matrix2d::Zero();

  // Scratch of the scoring.
  std::vector<int> used_;
  std::vector<double> terms_;
  std::vector<int> found_;
  std::vector<char> took_;
};

bool Matcher::Finish(bool ok, const std::string& message) {
  rep_.success = ok;
  rep_.message = message;
  rep_.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0_).count();
  if (report_out_) *report_out_ = rep_;
  return ok;
}

bool Matcher::Run(ConstellationMatchingReport* report_out) {
  t0_ = Clock::now();
  report_out_ = report_out;
  rep_.num_local = n_;
  if (orbital_.empty()) return Finish(false, "empty orbital network");
  if (n_ < o_.MinLandmarks())
    return Finish(false, "too few landmarks: " + std::to_string(n_) + " < " + std::to_string(o_.MinLandmarks()));
  if (!SetWindow()) return Finish(false, "no orbital landmark in the search window");
  SetRegion();
  if (!ListTriangles())
    return Finish(false, "no well-shaped local triangle (landmarks collinear, coincident or closer than " +
                             Fmt("%.1f", min_side_) + " m)");
  PlanIncremental();
  SearchAll();
  Remember();
  if (top_.empty() && rep_.hypotheses > 0)
    return Finish(false, "no consistent match: all " + std::to_string(rep_.hypotheses) + " hypotheses score below " +
                             Fmt("%.1f", o_.min_score - prune_margin_));
  if (top_.empty())
    return Finish(false, "no consistent match: no orbital triplet agrees with " + std::to_string(rep_.triangles_tried) +
                             (new_only_ ? " local triangles with a new landmark" : " local triangles") +
                             " inside the search window");
  return Decide();
}

// The search window from the input pose covariance (pivot: the rover);
// false when no orbital landmark lies in it.
bool Matcher::SetWindow() {
  c_ = local_.odom_from_rover.translation();
  prior_ = 0.5 * (input_cov_ + input_cov_.transpose());
  const double floor_xy = o_.min_window_radius_m / o_.window_sigmas;
  prior_.topLeftCorner<2, 2>() += floor_xy * floor_xy * Eigen::Matrix2d::Identity();
  const double floor_yaw = DegToRad(o_.min_window_yaw_deg) / o_.window_sigmas;
  prior_(2, 2) = std::max(prior_(2, 2), floor_yaw * floor_yaw);
  sigma_yaw_ = std::sqrt(prior_(2, 2));
  double orb_sigma = 0;
  for (const auto& l : orbital_.landmarks()) orb_sigma = std::max(orb_sigma, l.sigma_m);
  orb_var_ = orb_sigma * orb_sigma;

  rover_var_.resize(n_);
  window_r_.resize(n_);
  centre_ = Eigen::Vector2d::Zero();
  for (int m = 0; m < n_; ++m) {
    rover_var_[m] = local_.RoverVariance(m);
    const Eigen::Vector2d e = local_.points[m] - c_;
    Eigen::Matrix<double, 2, 3> j;
    j << 1, 0, -e.y(), 0, 1, e.x();
    const Eigen::Matrix2d w = j * prior_ * j.transpose() + (rover_var_[m] + orb_var_) * Eigen::Matrix2d::Identity();
    window_r_[m] = o_.window_sigmas * loc::MaxSigma(w);
    centre_ += local_.points[m];
  }
  centre_ /= n_;
  pts_ = &local_.points;
  var_of_ = &rover_var_;
  {
    // The union of the windows, counted through a mark per landmark (a sort
    // of every window's landmarks was 2 % of a run at 60 m windows).
    std::vector<int> near;
    std::vector<char> seen(orbital_.size(), 0);
    for (int m = 0; m < n_; ++m) {
      near.clear();
      orbital_.Near(local_.points[m], window_r_[m], &near);
      for (int k : near) rep_.num_orbital_in_window += !seen[k], seen[k] = 1;
    }
  }
  return rep_.num_orbital_in_window > 0;
}

// The index's region, the orbital density and the hypothesis budget.
void Matcher::SetRegion() {
  double roi_r = 0;
  for (int m = 0; m < n_; ++m) roi_r = std::max(roi_r, (local_.points[m] - centre_).norm() + window_r_[m]);
  // This attempt's region, whatever an earlier attempt's was: the density
  // below is counted over it.
  index_->SetRegion(orbital_, centre_, roi_r + o_.index_margin_m, o_.index);
  // Landmarks per m^2 where landmarks can be: over the whole search region
  // a wide window reaches past the mapped area, and a diluted density
  // credited every chance match (1 rock / 4 m^2 read as 1 / 11 m^2: about a
  // nat per match, wrong poses 15-37 m off accepted on p17_07_dense).
  density_ = index_->density_per_m2();
  // The transforms this attempt scores at most.
  budget_ = o_.budget_density_m2 > 0 && density_ > o_.budget_density_m2
                ? std::max(1, static_cast<int>(o_.max_hypotheses * (o_.budget_density_m2 / density_)))
                : o_.max_hypotheses;
  rep_.budget = budget_;
  rep_.density_per_m2 = density_;
}

// The local triangle of landmarks i < j < k (dij = |i j|), if it is
// well-shaped.
bool Matcher::MakeTriangle(int i, int j, int k, double dij, LocalTriangle* t) const {
  const double djk = (local_.points[j] - local_.points[k]).norm();
  const double dki = (local_.points[k] - local_.points[i]).norm();
  if (dij < min_side_ || dij > max_side_ || djk < min_side_ || djk > max_side_ || dki < min_side_ || dki > max_side_)
    return false;
  const Eigen::Vector2d &pi = local_.points[i], &pj = local_.points[j], &pk = local_.points[k];
  auto ok = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& cc) {
    const Eigen::Vector2d u = b - a, v = cc - a;
    return u.dot(v) <= cos_min_ * u.norm() * v.norm();
  };
  if (!ok(pi, pj, pk) || !ok(pj, pk, pi) || !ok(pk, pi, pj)) return false;
  const double cross = (pj - pi).x() * (pk - pi).y() - (pj - pi).y() * (pk - pi).x();
  const std::array<int, 3> ccw = cross > 0 ? std::array<int, 3>{i, j, k} : std::array<int, 3>{i, k, j};
  double side[3], tol[3];
  for (int e = 0; e < 3; ++e) {
    const int a = ccw[e], b = ccw[(e + 1) % 3];
    side[e] = (local_.points[a] - local_.points[b]).norm();
    tol[e] = o_.side_tolerance_sigmas * std::sqrt(pair_var_[a * n_ + b] + 2 * orb_var_);
  }
  // The index pairs the orbital landmarks at sides 0 and 2 from a first
  // vertex, so many as the annuli's areas (side x tolerance) multiplied:
  // the widest annulus is side 1, away from the first vertex.
  int widest = 0;
  for (int e = 1; e < 3; ++e)
    if (side[e] * tol[e] > side[widest] * tol[widest]) widest = e;
  const int r = (widest + 2) % 3;
  double logtol = 0;
  for (int e = 0; e < 3; ++e) {
    t->v[e] = ccw[(r + e) % 3];
    t->s[e] = side[(r + e) % 3];
    t->tol[e] = tol[(r + e) % 3];
    logtol += std::log(t->tol[e]);
  }
  t->priority = std::log(conf_[i] * conf_[j] * conf_[k]) - logtol;
  return true;
}

// The landmarks' pair variances and inlier priors, and the well-shaped
// local triangles, most promising first; false when there is none.
bool Matcher::ListTriangles() {
  pair_var_.assign(static_cast<size_t>(n_) * n_, 0.0);
  for (int i = 0; i < n_; ++i)
    for (int k = i + 1; k < n_; ++k) pair_var_[i * n_ + k] = pair_var_[k * n_ + i] = local_.PairVariance(i, k);
  // Confidence that a local landmark is a rock of the orbital network (not
  // gravel or a DEM artefact), from its measured size; its inlier prior.
  conf_.resize(n_);
  p_in_.resize(n_);
  log_miss_.resize(n_);
  for (int m = 0; m < n_; ++m) {
    const auto& l = local_.landmarks[m];
    const double ch = std::clamp((l.height_m - o_.min_confident_height_m) /
                                     std::max(1e-6, o_.confident_height_m - o_.min_confident_height_m), 0.0, 1.0);
    const double cd = std::clamp((l.diameter_m - o_.min_confident_diameter_m) /
                                     std::max(1e-6, o_.confident_diameter_m - o_.min_confident_diameter_m), 0.0, 1.0);
    conf_[m] = std::max(0.05, ch * cd);
    p_in_[m] = o_.inlier_prior * conf_[m];
    log_miss_[m] = std::log(1 - p_in_[m]);
  }
  cos_min_ = std::cos(DegToRad(o_.index.min_angle_deg));
  min_side_ = o_.index.min_side_m;
  max_side_ = o_.index.max_side_m;
  for (int i = 0; i < n_; ++i)
    for (int j = i + 1; j < n_; ++j) {
      const double dij = (local_.points[i] - local_.points[j]).norm();
      if (dij < min_side_ || dij > max_side_) continue;
      LocalTriangle t;
      for (int k = j + 1; k < n_; ++k)
        if (MakeTriangle(i, j, k, dij, &t)) tris_.push_back(t);
    }
  rep_.local_triangles = static_cast<int>(tris_.size());
  if (tris_.empty()) return false;
  std::stable_sort(tris_.begin(), tris_.end(),
                   [](const LocalTriangle& a, const LocalTriangle& b) { return a.priority > b.priority; });
  max_tris_ = static_cast<size_t>(o_.max_local_triangles);
  full_search_ = std::min(tris_.size(), max_tris_);
  return true;
}

// Incremental search: the triangles of landmarks an earlier attempt
// searched with gave their hypotheses then, and the best of them are
// scored again. Only when some landmarks are new: with none (a forced
// attempt) every triangle is searched again.
void Matcher::PlanIncremental() {
  const bool incremental = memory_ != nullptr;
  if (incremental && memory_->orbital_serial != orbital_.serial()) memory_->Clear();
  std::vector<char> searched(n_, 0);
  int num_searched = 0;
  if (incremental)
    for (int m = 0; m < n_; ++m)
      num_searched += searched[m] =
          std::binary_search(memory_->searched_ids.begin(), memory_->searched_ids.end(), local_.landmarks[m].id);
  new_only_ = num_searched > 0 && num_searched < n_;
  // The previous attempt's best hypotheses (a whole search finds them
  // itself), on the local triangles still well-shaped among those a whole
  // search would try, their orbital vertices in the triangle's order.
  if (new_only_)
    for (const MatchMemory::Carried& h : memory_->carried) {
      int m[3] = {0, 0, 0};
      bool all = true;
      for (int e = 0; e < 3 && all; ++e) {
        while (m[e] < n_ && local_.landmarks[m[e]].id != h.local_ids[e]) ++m[e];
        all = m[e] < n_;
      }
      int sorted[3] = {m[0], m[1], m[2]};
      std::sort(sorted, sorted + 3);
      LocalTriangle t;
      // Among the triangles a whole search tries (ties of priority aside).
      if (!all ||
          !MakeTriangle(sorted[0], sorted[1], sorted[2],
                        (local_.points[sorted[0]] - local_.points[sorted[1]]).norm(), &t) ||
          t.priority < tris_[full_search_ - 1].priority)
        continue;
      std::array<int, 3> orb{};
      for (int e = 0; e < 3; ++e)
        for (int f = 0; f < 3; ++f)
          if (t.v[e] == m[f]) orb[e] = h.orbital[f];
      carried_.push_back({t, orb});
    }
  if (new_only_)
    tris_.erase(std::remove_if(tris_.begin(), tris_.end(),
                               [&](const LocalTriangle& t) {
                                 return searched[t.v[0]] && searched[t.v[1]] && searched[t.v[2]];
                               }),
                tris_.end());
  if (tris_.size() > max_tris_) tris_.resize(max_tris_);
  rep_.triangles_skipped = static_cast<int>(full_search_ - std::min(full_search_, tris_.size()));
}

// Two hypotheses are distinct when they place the local network
// differently: a bound on the largest displacement of a local landmark
// (centroid shift + heading change x the network's radius) above
// distinct_m. Comparing rover poses instead would call two noisy triangles
// of the same correspondences distinct: a few degrees of heading move the
// rover, metres from the network, more than the landmarks.
bool Matcher::Distinct(const Hypothesis& a, const Hypothesis& b) const {
  const double dyaw = std::abs(WrapAngle(a.yaw - b.yaw));
  return (a.centroid - b.centroid).norm() + dyaw * spread_ > o_.distinct_m || dyaw > distinct_yaw_;
}

// The best `keep` mutually distinct hypotheses, best first.
void Matcher::InsertInto(std::vector<Hypothesis>& list, size_t keep, const Hypothesis& h) const {
  // Full, and h no better than the last: whether h is distinct from every
  // entry (it would be sorted last and dropped) or not (an entry at least
  // as good covers it), nothing changes.
  if (list.size() >= keep && h.score <= list.back().score) return;
  for (const auto& t : list)
    if (!Distinct(t, h) && t.score >= h.score) return;
  list.erase(std::remove_if(list.begin(), list.end(), [&](const Hypothesis& t) { return !Distinct(t, h); }),
             list.end());
  list.push_back(h);
  std::stable_sort(list.begin(), list.end(), [](const Hypothesis& a, const Hypothesis& b) { return a.score > b.score; });
  if (list.size() > keep) list.resize(keep);
}

void Matcher::Insert(const Hypothesis& h) {
  InsertInto(top_, kTop, h);
  if (memory_ == nullptr || (best_scored_.size() >= kCarry && h.score <= best_scored_.back().score)) return;
  best_scored_.insert(std::upper_bound(best_scored_.begin(), best_scored_.end(), h,
                                       [](const Hypothesis& a, const Hypothesis& b) { return a.score > b.score; }),
                      h);
  if (best_scored_.size() > kCarry) best_scored_.pop_back();
}

TriangleGeometry Matcher::Geometry(const std::array<int, 3>& v) const {
  TriangleGeometry g;
  g.var = (pair_var_[v[0] * n_ + v[1]] + pair_var_[v[1] * n_ + v[2]] + pair_var_[v[2] * n_ + v[0]]) / 3.0 + orb_var_;
  g.centroid = (local_.points[v[0]] + local_.points[v[1]] + local_.points[v[2]]) / 3.0;
  for (int e = 0; e < 3; ++e) g.r2 = std::max(g.r2, (local_.points[v[e]] - g.centroid).squaredNorm());
  return g;
}

void Matcher::MakeGates(const std::array<int, 3>& tri_l, double tri_var, const Eigen::Vector2d& tri_c, double tri_r2,
                        Gates* g) const {
  g->var.assign(n_, 0.0);
  g->radius.assign(n_, 0.0);
  g->upper.assign(n_, 0.0);
  g->tail.assign(n_ + 1, 0.0);
  g->skip = tri_l;
  for (int m = 0; m < n_; ++m) {
    if (m == tri_l[0] || m == tri_l[1] || m == tri_l[2]) continue;
    double var;
    if (tri_l[0] < 0) {
      var = (*var_of_)[m] + orb_var_;  // against a pose fixed by all the matches
    } else {
      const double pv =
          std::min({pair_var_[m * n_ + tri_l[0]], pair_var_[m * n_ + tri_l[1]], pair_var_[m * n_ + tri_l[2]]});
      const double lever2 = (local_.points[m] - tri_c).squaredNorm() / tri_r2;
      var = pv + orb_var_ + tri_var * (1.0 + lever2) / 3.0;
    }
    g->var[m] = var;
    g->radius[m] = o_.gate_sigmas * std::sqrt(var);
    g->upper[m] = Term(m, ChanceRatio(0, var));
  }
  for (int m = n_ - 1; m >= 0; --m) g->tail[m] = g->tail[m + 1] + std::max(g->upper[m], 0.0);
  g->ordered = false;
}

// Landmark m's nearest orbital landmark within its gate under the
// hypothesis (t: its translation, (ct, st) the cosine and sine of its yaw),
// or -1; the squared distance in *d2.
int Matcher::Counterpart(int m, const Eigen::Vector2d& t, double ct, double st, const Gates& g, double* d2) const {
  const Eigen::Vector2d& p = (*pts_)[m];
  return orbital_.Nearest(Eigen::Vector2d(ct * p.x() - st * p.y() + t.x(), st * p.x() + ct * p.y() + t.y()),
                          g.radius[m], d2);
}

// Mixture likelihood ratio against "placed at random": a landmark is in the
// orbital network with probability P (its inlier prior), then its
// counterpart is Gaussian around the prediction, else it explains nothing:
// log(1 - P + P N(d; var) / density). A wrong hypothesis scores negative on
// average, a right one positive. Scoring stops (returns -inf) as soon as
// even perfect matches of the remaining landmarks could not reach `cutoff`.
double Matcher::Score(const Eigen::Vector2d& t, double ct, double st, const std::array<int, 3>& tri_o, const Gates& g,
                      double cutoff, int* extra, std::vector<std::pair<int, int>>* matches) {
  used_.assign(tri_o.begin(), tri_o.end());
  double s = 0;
  *extra = 0;
  for (int m = 0; m < n_; ++m) {
    if (m == g.skip[0] || m == g.skip[1] || m == g.skip[2]) continue;
    if (s + g.tail[m] < cutoff) return -std::numeric_limits<double>::infinity();
    double d2 = 0;
    const int k = Counterpart(m, t, ct, st, g, &d2);
    if (k < 0 || std::find(used_.begin(), used_.end(), k) != used_.end()) {
      s += log_miss_[m];
      continue;
    }
    const double ratio = ChanceRatio(d2, g.var[m]);
    s += Term(m, ratio);
    if (ratio <= 1) continue;  // no better than chance: not a match
    ++*extra;
    used_.push_back(k);
    if (matches) matches->push_back({m, k});
  }
  return s;
}

// The score of a hypothesis that is dropped below `cutoff`, by a route that
// stops sooner: the landmarks in the order in which a miss costs the most,
// each scored with its nearest counterpart whatever the others took (a
// counterpart taken scores a miss: so an upper bound), the bound checked
// against the cutoff as in Score(). When no two landmarks found one
// counterpart that either took, the terms are Score()'s, summed in its
// order (the same bits); otherwise Score() is asked.
double Matcher::ScoreBounded(const Eigen::Vector2d& t, double ct, double st, const std::array<int, 3>& tri_o,
                             Gates& g, double cutoff, int* extra) {
  if (!g.ordered) {
    g.order.clear();
    for (int m = 0; m < n_; ++m)
      if (m != g.skip[0] && m != g.skip[1] && m != g.skip[2]) g.order.push_back(m);
    auto cost = [&](int m) { return std::max(g.upper[m], 0.0) - log_miss_[m]; };
    std::stable_sort(g.order.begin(), g.order.end(), [&](int a, int b) { return cost(a) > cost(b); });
    g.order_tail.assign(g.order.size() + 1, 0.0);
    for (size_t i = g.order.size(); i-- > 0;) g.order_tail[i] = g.order_tail[i + 1] + std::max(g.upper[g.order[i]], 0.0);
    g.ordered = true;
  }
  double s = 0;
  for (size_t i = 0; i < g.order.size(); ++i) {
    const int m = g.order[i];
    if (s + g.order_tail[i] < cutoff) return -std::numeric_limits<double>::infinity();
    double d2 = 0;
    const int k = Counterpart(m, t, ct, st, g, &d2);
    took_[m] = 0;
    if (k < 0 || k == tri_o[0] || k == tri_o[1] || k == tri_o[2]) {
      found_[m] = -1;
      terms_[m] = log_miss_[m];
    } else {
      found_[m] = k;
      const double ratio = ChanceRatio(d2, g.var[m]);
      terms_[m] = Term(m, ratio);
      took_[m] = ratio > 1;
    }
    s += terms_[m];
  }
  for (size_t i = 0; i < g.order.size(); ++i)
    for (size_t j = i + 1; j < g.order.size(); ++j) {
      const int a = g.order[i], b = g.order[j];
      if (found_[a] >= 0 && found_[a] == found_[b] && (took_[a] || took_[b]))
        return Score(t, ct, st, tri_o, g, cutoff, extra, nullptr);
    }
  double total = 0;
  *extra = 0;
  for (int m = 0; m < n_; ++m) {
    if (m == g.skip[0] || m == g.skip[1] || m == g.skip[2]) continue;
    total += terms_[m];
    *extra += took_[m];
  }
  return total;
}

// The hypotheses: the carried ones first, then the local triangles' until
// the budget is spent or one is overwhelming; and what the thresholds count.
void Matcher::SearchAll() {
  for (int m = 0; m < n_; ++m) spread_ = std::max(spread_, (local_.points[m] - centre_).norm());
  distinct_yaw_ = DegToRad(o_.distinct_yaw_deg);
  // Hypotheses below the best by more than any margin the decision could
  // use do not matter: prune them. Nor do those below the acceptance
  // threshold by that margin: if the best passes it they cannot make it
  // ambiguous, and if it does not there is no estimate anyway. The threshold
  // grows with the hypotheses counted, of which those counted so far are a
  // lower bound (docs/cm.md, Speed).
  prune_margin_ =
      o_.ambiguity_margin + o_.ambiguity_margin_per_log_hypothesis * std::log1p(o_.max_hypotheses) + 1.0;
  counted_memory_ = new_only_ && memory_->counted_triangles > 0
                        ? memory_->counted_hypotheses * rep_.triangles_skipped / memory_->counted_triangles
                        : 0.0;
  counted_from_ = new_only_ ? std::numeric_limits<int>::max() : 0;
  floor_score_ = o_.min_score;
  const TripletIndex::CacheStats stats0 = index_->cache_stats();

  for (const auto& [tri, triplet] : carried_) {
    ++rep_.carried;
    SearchTriangle(tri, &triplet);
  }
  const int carried_hypotheses = rep_.hypotheses;
  counted_from_ = carried_hypotheses;
  for (const auto& tri : tris_) {
    if (budget_spent_ || (!top_.empty() && top_[0].score >= o_.early_stop_score)) break;
    ++rep_.triangles_tried;
    SearchTriangle(tri, nullptr);
  }
  // What the thresholds count: the hypotheses a search of every triangle
  // would have scored, those of the new triangles plus those the earlier
  // attempts counted, in proportion of their triangles still in the network.
  // Under a budget cut for the density, the triangles not reached count as
  // many hypotheses as those tried gave, up to max_hypotheses: the
  // thresholds read what the whole budget would have counted.
  double new_counted = rep_.hypotheses - carried_hypotheses;
  // (At least the hypotheses scored: they number budget < max_hypotheses,
  // and tris_.size() >= triangles_tried.)
  if (budget_spent_ && budget_ < o_.max_hypotheses)
    new_counted = std::min<double>(o_.max_hypotheses, new_counted * tris_.size() / rep_.triangles_tried);
  rep_.counted_hypotheses = carried_hypotheses + new_counted;
  if (new_only_ && memory_->counted_triangles > 0)
    rep_.counted_hypotheses =
        std::min<double>(o_.max_hypotheses, new_counted + memory_->counted_hypotheses * rep_.triangles_skipped /
                                                                memory_->counted_triangles);
  rep_.cached_queries = static_cast<int>(index_->cache_stats().hits - stats0.hits);
  rep_.enumerated_queries = static_cast<int>(index_->cache_stats().misses - stats0.misses);
}

// The hypotheses of a local triangle: those of the orbital triplets the
// index finds for it, or of the one `triplet` given.
void Matcher::SearchTriangle(const LocalTriangle& tri, const std::array<int, 3>* triplet) {
  TriangleSearch ts;
  ts.tri = &tri;
  const TriangleGeometry tg = Geometry(tri.v);
  ts.centroid = tg.centroid;
  for (int e = 0; e < 3; ++e) ts.src[e] = local_.points[tri.v[e]], ts.arm[e] = ts.src[e] - tg.centroid;
  MakeGates(tri.v, tg.var, tg.centroid, tg.r2, &gates_);
  // What depends on the triangle only: the prior widened by the triangle
  // transform's own uncertainty (yaw: point error over the triangle size;
  // position: point error carried to the rover), its inverses and the
  // heading gate as a bound on the cosine (no angle per orbital triplet).
  const double yaw_var = tg.var / (1.5 * tg.r2);
  const double pos_var = tg.var * (1.0 / 3.0 + (c_ - tg.centroid).squaredNorm() / (3.0 * tg.r2));
  Eigen::Matrix3d hp = prior_;
  hp.topLeftCorner<2, 2>() += pos_var * Eigen::Matrix2d::Identity();
  hp(2, 2) += yaw_var;
  ts.hp_xy_inv = hp.topLeftCorner<2, 2>().inverse();
  ts.hp_inv = hp.inverse();
  ts.yaw_gate = o_.window_sigmas * std::sqrt(sigma_yaw_ * sigma_yaw_ + yaw_var);
  ts.cos_gate = ts.yaw_gate < M_PI ? std::cos(ts.yaw_gate) : -2.0;
  ts.window2 = o_.window_sigmas * o_.window_sigmas;
  for (int e = 0; e < 3; ++e) ts.window_r[e] = window_r_[tri.v[e]];
  auto visit = [&](int v0, int v1, int v2) { Visit(ts, v0, v1, v2); };
  if (triplet != nullptr) {
    // Only if the query of the triangle would visit it: its landmarks
    // moved since, and so did the windows. (Without the side cone: for one
    // triplet the heading gate in Visit() decides the same for less.)
    const std::array<int, 3>& ov = *triplet;
    if (index_->Admits(tri.s[0], tri.s[1], tri.s[2], tri.tol[0], tri.tol[1], tri.tol[2], ts.src.data(), ts.window_r,
                       SideCone(), ov[0], ov[1], ov[2]))
      visit(ov[0], ov[1], ov[2]);
    return;
  }
  // The heading gate on the triangle's sides, for the index (a necessary
  // condition: the same hypotheses, fewer triplets enumerated).
  const SideCone cone = SideCone::OfRotationGate(ts.src.data(), tri.s[0], tri.s[1], tri.s[2], tri.tol[0], tri.tol[1],
                                                 tri.tol[2], o_.index.min_angle_deg, ts.yaw_gate);
  // A new triangle of an incremental search is asked once. In a search of
  // every triangle, one of the same landmarks is asked again at a later
  // whole search of the run (every attempt without `memory`, a forced one,
  // the decision of a wide one): the index answers it from its cache (the
  // same visits). The key names the triangle by its landmark ids, 21 bits
  // each (beyond, keys may collide: the cache then enumerates more, never
  // answers wrong).
  const uint64_t key = (static_cast<uint64_t>(local_.landmarks[tri.v[0]].id) << 42) ^
                       (static_cast<uint64_t>(local_.landmarks[tri.v[1]].id) << 21) ^
                       static_cast<uint64_t>(local_.landmarks[tri.v[2]].id);
  if (new_only_)
    index_->Query(tri.s[0], tri.s[1], tri.s[2], tri.tol[0], tri.tol[1], tri.tol[2], ts.src.data(), ts.window_r, cone,
                  visit);
  else
    index_->QueryCached(key, tri.s[0], tri.s[1], tri.s[2], tri.tol[0], tri.tol[1], tri.tol[2], ts.src.data(),
                        ts.window_r, cone, visit);
}

// The hypothesis of the search's triangle on orbital triplet (v0, v1, v2):
// scored, and kept unless pruned.
void Matcher::Visit(const TriangleSearch& ts, int v0, int v1, int v2) {
  if (budget_spent_) return;
  const int ov[3] = {v0, v1, v2};
  // The least-squares rigid transform of the triangle onto the triplet, in
  // closed form.
  const Eigen::Vector2d qc = (orbital_.point(ov[0]) + orbital_.point(ov[1]) + orbital_.point(ov[2])) / 3.0;
  double sdot = 0, scross = 0;
  for (int e = 0; e < 3; ++e) {
    const Eigen::Vector2d b = orbital_.point(ov[e]) - qc;
    sdot += ts.arm[e].dot(b);
    scross += ts.arm[e].x() * b.y() - ts.arm[e].y() * b.x();
  }
  const double norm = std::sqrt(sdot * sdot + scross * scross);  // not hypot(): a libm call, no overflow here
  if (!(norm > 0)) return;
  const double ct = sdot / norm, st = scross / norm;
  if (ct < ts.cos_gate) return;  // |yaw| beyond the heading gate
  const Eigen::Vector2d& tri_c = ts.centroid;
  const Eigen::Vector2d tr(qc.x() - (ct * tri_c.x() - st * tri_c.y()), qc.y() - (st * tri_c.x() + ct * tri_c.y()));
  const Eigen::Vector2d rover(ct * c_.x() - st * c_.y() + tr.x(), st * c_.x() + ct * c_.y() + tr.y());
  const Eigen::Vector2d dt = rover - c_;
  if (dt.dot(ts.hp_xy_inv * dt) > ts.window2) return;
  if (++rep_.hypotheses >= budget_) budget_spent_ = true;
  // The acceptance threshold grows with the hypotheses counted: at least
  // with those counted so far (the earlier attempts' share included).
  const double counted_lower =
      std::min<double>(o_.max_hypotheses, counted_memory_ + std::max(0, rep_.hypotheses - counted_from_));
  // Taken again when the count has grown by a percent (an older value is
  // lower: still a bound), not a log per hypothesis.
  if (counted_lower > floor_counted_ * 1.01 + 1) {
    floor_counted_ = counted_lower;
    floor_score_ = o_.min_score + o_.min_score_per_log_hypothesis * std::log1p(counted_lower);
  }
  const double bar = top_.empty() ? floor_score_ : std::max(top_[0].score, floor_score_);
  // Bayesian weighting by the input pose prior (relative to its peak): far
  // hypotheses need more evidence. The scoring runs against a cutoff with a
  // lower bound of the prior's term that needs no angle
  // (PriorTermLowerBound). A hypothesis whose scoring stops below it is
  // below the exact cutoff too; one that does not has its exact score and
  // is held to the exact cutoff (the same hypotheses kept, the yaw's atan2
  // for those only).
  const double prior_lower = o_.use_prior ? PriorLower(ts.hp_inv, dt, ct, st) : 0.0;
  int extra = 0;
  const std::array<int, 3> tri_o{ov[0], ov[1], ov[2]};
  const double cutoff_lower = bar - prune_margin_ + prior_lower;
  // Below the cutoff a hypothesis is dropped, whether its scoring stopped
  // early or not: what is kept does not depend on the order in which its
  // landmarks were scored.
  const double raw = o_.bounded_scoring ? ScoreBounded(tr, ct, st, tri_o, gates_, cutoff_lower, &extra)
                                        : Score(tr, ct, st, tri_o, gates_, cutoff_lower, &extra, nullptr);
  if (!(raw >= cutoff_lower)) {
    ++rep_.pruned;
    return;
  }
  const double yaw = std::atan2(scross, sdot);
  double prior_nll = 0;
  if (o_.use_prior) {
    const Eigen::Vector3d d(dt.x(), dt.y(), yaw);
    prior_nll = 0.5 * d.dot(ts.hp_inv * d);
  }
  if (!(raw >= bar - prune_margin_ + prior_nll)) {
    ++rep_.pruned;
    return;
  }
  Hypothesis h;
  h.world_from_odom = Pose2(tr.x(), tr.y(), yaw);
  h.rover = rover;
  h.centroid = Eigen::Vector2d(ct * centre_.x() - st * centre_.y() + tr.x(),
                               st * centre_.x() + ct * centre_.y() + tr.y());
  h.yaw = WrapAngle(yaw + local_.odom_from_rover.yaw);
  h.tri_local = ts.tri->v;
  h.tri_orbital = tri_o;
  h.extra = extra;
  h.score = raw - prior_nll;
  Insert(h);
}

// What the next attempt of the run reads (incremental).
void Matcher::Remember() {
  if (memory_ == nullptr) return;
  memory_->orbital_serial = orbital_.serial();
  memory_->searched_ids.clear();
  for (int m = 0; m < n_; ++m) memory_->searched_ids.push_back(local_.landmarks[m].id);
  std::sort(memory_->searched_ids.begin(), memory_->searched_ids.end());
  // The best distinct poses (the witnesses of an ambiguity) and the best
  // triangles whatever their pose: another triangle of a pose may score
  // better than its best one once its landmarks are measured better.
  memory_->carried.clear();
  auto carry = [&](const Hypothesis& h) {
    MatchMemory::Carried cdt;
    for (int e = 0; e < 3; ++e) cdt.local_ids[e] = local_.landmarks[h.tri_local[e]].id;
    cdt.orbital = h.tri_orbital;
    for (const auto& c : memory_->carried)
      if (c.local_ids == cdt.local_ids && c.orbital == cdt.orbital) return;
    memory_->carried.push_back(cdt);
  };
  for (const Hypothesis& h : top_) carry(h);
  for (const Hypothesis& h : best_scored_) carry(h);
  memory_->counted_hypotheses = rep_.counted_hypotheses;
  memory_->counted_triangles = static_cast<double>(full_search_);
}

// Weighted least squares on a hypothesis' matches, twice (the triangle and
// the matches that scored it, then every landmark re-gated against the
// refined pose, triangle included); under a stated odometry drift, three
// more passes that estimate it with the pose.
//
// Under a stated drift the network is bent: a landmark seen D m before is
// displaced by its drift Jacobian times (scale, heading rate). A refinement
// estimates the two with the pose, alternately (the drift given the pose by
// weighted least squares with the stated sigmas as its prior, then the pose
// on the corrected points), and scores the corrected network under the
// variances less the drift, plus what remains uncertain of it; the prior's
// cost of the estimated drift is subtracted from the score. Without it the
// drift could only widen the gates, and a true match was worth too little to
// be accepted.
void Matcher::Refine(const Hypothesis& h, Refined* r) {
  struct ScoredOn {  // restores the network's points when a refinement ends
    const std::vector<Eigen::Vector2d>*& p;
    const std::vector<double>*& v;
    const std::vector<Eigen::Vector2d>* p0;
    const std::vector<double>* v0;
    ~ScoredOn() { p = p0, v = v0; }
  } restore{pts_, var_of_, pts_, var_of_};
  r->h = h;
  r->loo_score = h.score;
  Pose2 t = h.world_from_odom;
  Eigen::Vector2d drift_est = Eigen::Vector2d::Zero();
  const int passes = drift_ ? 5 : 2;
  for (int pass = 0; pass < passes; ++pass) {
    r->matches.clear();
    int extra = 0;
    if (pass >= 2) {
      // The drift given the pose and the last pass' matches.
      Eigen::Matrix2d a = drift_info_;
      Eigen::Vector2d b = Eigen::Vector2d::Zero();
      Eigen::Matrix2d rot;
      rot << std::cos(t.yaw), -std::sin(t.yaw), std::sin(t.yaw), std::cos(t.yaw);
      for (const auto& [m, k] : r->matches_prev) {
        const double sk = orbital_.landmarks()[k].sigma_m;
        const double w = 1.0 / (var_no_drift_[m] + sk * sk);
        const Eigen::Matrix2d jm = rot * local_.drift_jacobian[m];
        a += w * jm.transpose() * jm;
        b += w * jm.transpose() * (orbital_.point(k) - t * local_.points[m]);
      }
      const Eigen::Matrix2d cov = a.inverse();
      drift_est = cov * b;
      corrected_.resize(n_);
      corrected_var_.resize(n_);
      for (int m = 0; m < n_; ++m) {
        const Eigen::Matrix2d& jm = local_.drift_jacobian[m];
        corrected_[m] = local_.points[m] + jm * drift_est;
        const double s = loc::MaxSigma(jm * cov * jm.transpose());
        corrected_var_[m] = var_no_drift_[m] + s * s;
      }
      pts_ = &corrected_;
      var_of_ = &corrected_var_;
    }
    if (pass == 0) {
      for (int e = 0; e < 3; ++e) r->matches.push_back({h.tri_local[e], h.tri_orbital[e]});
      const TriangleGeometry tg = Geometry(h.tri_local);
      MakeGates(h.tri_local, tg.var, tg.centroid, tg.r2, &gates_);
      ScorePose(t, h.tri_orbital, gates_, &extra, &r->matches);
    } else {
      MakeGates({-1, -1, -1}, 0.0, c_, 1.0, &gates_);
      ScorePose(t, {-1, -1, -1}, gates_, &extra, &r->matches);
    }
    r->matches_prev = r->matches;
    std::vector<loc::Correspondence2d> corr;
    corr.reserve(r->matches.size());
    for (const auto& [m, k] : r->matches) {
      loc::Correspondence2d cc;
      cc.src = (*pts_)[m];
      cc.dst = orbital_.point(k);
      cc.src_covariance = (*var_of_)[m] * Eigen::Matrix2d::Identity();
      const double s = orbital_.landmarks()[k].sigma_m;
      cc.dst_covariance = s * s * Eigen::Matrix2d::Identity();
      corr.push_back(cc);
    }
    if (static_cast<int>(corr.size()) < 3) {
      r->message = "refinement lost its matches";
      return;
    }
    r->fit = loc::FitRigid2d(corr, fit_options_);
    if (!r->fit.success) {
      r->message = "refinement failed: " + r->fit.message;
      return;
    }
    t = r->fit.dst_from_src;
  }
  r->ok = true;
  r->drift = drift_est;
  const double drift_nll = drift_ ? 0.5 * drift_est.dot(drift_info_ * drift_est) : 0.0;
  if (!o_.rescore_refined) return;
  // The score at the refined pose: the landmarks outside the triangle
  // (which agrees by construction) against the gates of a pose fixed by all
  // the matches, less the prior at that pose.
  Hypothesis& g = r->h;
  g.world_from_odom = t;
  g.rover = t * c_;
  g.centroid = t * centre_;
  g.yaw = WrapAngle(t.yaw + local_.odom_from_rover.yaw);
  MakeGates({-1, -1, -1}, 0.0, c_, 1.0, &gates_);
  gates_.skip = h.tri_local;
  g.score = ScorePose(t, h.tri_orbital, gates_, &g.extra, nullptr);
  // A matched landmark is scored by its leave-one-out residual, that of the
  // pose fitted without it (r_i / (I - H_ii) of the linearised weighted fit;
  // rotation about the weighted centroid): scored at the pose fitted to
  // them, the chance neighbours a wrong hypothesis' refinement snapped onto
  // would count in full (in a dense field, 1 rock per 9 m^2, that gave
  // 6-match wrong fixes scoring 10-14 nats).
  std::vector<int> match_of(n_, -1), taken;
  std::vector<double> w(r->matches.size());
  double wsum = 0, wa2 = 0;
  Eigen::Vector2d wc = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < r->matches.size(); ++i) {
    const auto [m, k] = r->matches[i];
    match_of[m] = k;
    taken.push_back(k);
    const double sk = orbital_.landmarks()[k].sigma_m;
    w[i] = 1.0 / ((*var_of_)[m] + sk * sk);
    wsum += w[i];
    wc += w[i] * (t * (*pts_)[m]);
  }
  wc /= wsum;
  for (size_t i = 0; i < r->matches.size(); ++i) wa2 += w[i] * (t * (*pts_)[r->matches[i].first] - wc).squaredNorm();
  std::vector<double> weight_of(n_, 0.0);
  for (size_t i = 0; i < r->matches.size(); ++i) weight_of[r->matches[i].first] = w[i];
  double loo = 0;
  for (int m = 0; m < n_; ++m) {
    if (m == h.tri_local[0] || m == h.tri_local[1] || m == h.tri_local[2]) continue;
    const Eigen::Vector2d q = t * (*pts_)[m];
    double d2 = 0;
    bool found = false;
    if (match_of[m] >= 0) {
      const Eigen::Vector2d a(-(q - wc).y(), (q - wc).x());
      const Eigen::Matrix2d hm =
          weight_of[m] / wsum * Eigen::Matrix2d::Identity() + weight_of[m] / std::max(wa2, 1e-12) * a * a.transpose();
      const Eigen::Matrix2d im = Eigen::Matrix2d::Identity() - hm;
      if (im.determinant() > 1e-6) {
        d2 = (im.inverse() * (q - orbital_.point(match_of[m]))).squaredNorm();
        found = d2 <= gates_.radius[m] * gates_.radius[m];
      }
    } else {
      const int k = orbital_.Nearest(q, gates_.radius[m], &d2);
      found = k >= 0 && std::find(taken.begin(), taken.end(), k) == taken.end();
    }
    if (!found) {
      loo += log_miss_[m];
      continue;
    }
    loo += Term(m, ChanceRatio(d2, gates_.var[m]));
  }
  double prior_nll = 0;
  if (o_.use_prior) {
    const Eigen::Vector3d d(g.rover.x() - c_.x(), g.rover.y() - c_.y(), WrapAngle(t.yaw));
    prior_nll = 0.5 * d.dot(prior_.inverse() * d);
  }
  g.score -= prior_nll + drift_nll;
  r->loo_score = loo - prior_nll - drift_nll;
}

// The triangle transform is only as good as its three vertices: the gates
// of the far landmarks widen with their lever arm, so a true hypothesis
// with a dozen matches can score below min_score. Each of the best distinct
// hypotheses is refined and (rescore_refined) scored again at its refined
// pose; the decision is taken on those scores (local optimisation as in
// LO-RANSAC). Refinements that converge to one pose merge.
bool Matcher::Decide() {
  fit_options_ = o_.fit;
  fit_options_.use_pivot = true;
  fit_options_.pivot_in_src = c_;
  drift_ = local_.HasDrift() && local_.drift_jacobian.size() == static_cast<size_t>(n_);
  if (drift_) {
    var_no_drift_.resize(n_);
    for (int m = 0; m < n_; ++m) var_no_drift_[m] = local_.RoverVarianceWithoutDrift(m);
    const double ss = std::max(local_.scale_sigma, 1e-6), sw = std::max(local_.heading_rate_sigma, 1e-7);
    drift_info_.diagonal() << 1 / (ss * ss), 1 / (sw * sw);
  }
  std::vector<Refined> cands(top_.size());
  for (size_t i = 0; i < top_.size(); ++i) Refine(top_[i], &cands[i]);
  std::stable_sort(cands.begin(), cands.end(), [](const Refined& a, const Refined& b) { return a.h.score > b.h.score; });
  std::vector<const Refined*> kept;
  for (const auto& r : cands) {
    bool dup = false;
    for (const Refined* k : kept) dup |= !Distinct(k->h, r.h);
    if (!dup) kept.push_back(&r);
  }
  const Refined& bestr = *kept[0];
  const Hypothesis& best = bestr.h;
  rep_.best_score = best.score;
  rep_.second_score = kept.size() > 1 ? kept[1]->h.score : 0.0;
  rep_.best_extra = best.extra;
  rep_.second_distance_m = kept.size() > 1 ? (kept[1]->h.rover - best.rover).norm() : 0.0;
  rep_.best_world_from_rover = best.world_from_odom * local_.odom_from_rover;
  rep_.best_world_from_odom = best.world_from_odom;
  const double min_score = o_.min_score + o_.min_score_per_log_hypothesis * std::log1p(rep_.counted_hypotheses);
  // Acceptance on the cross-validated score: a hypothesis is not credited
  // with the fit of its refinement (a wrong one snaps onto chance
  // neighbours: 6-match wrong fixes scoring 10-14 nats on a 1 rock / 9 m^2
  // field); the ranking and the ambiguity test use the refined scores.
  const double accept_score = std::min(best.score, bestr.loo_score);
  rep_.best_accept_score = accept_score;
  if (accept_score < min_score || best.extra < o_.min_extra_inliers)
    return Finish(false, "no consistent match: best score " + Fmt("%.1f", accept_score) + " with " +
                             std::to_string(best.extra) + " matches beyond the triangle (need " +
                             Fmt("%.1f", min_score) + " and " + std::to_string(o_.min_extra_inliers) + ")");
  const double margin =
      o_.ambiguity_margin + o_.ambiguity_margin_per_log_hypothesis * std::log1p(rep_.counted_hypotheses);
  if (kept.size() > 1 && kept[1]->h.score > best.score - margin)
    return Finish(false, "ambiguous: best score " + Fmt("%.1f", best.score) + ", a pose " +
                             Fmt("%.1f", (kept[1]->h.rover - best.rover).norm()) + " m away scores " +
                             Fmt("%.1f", kept[1]->h.score));
  if (!bestr.ok) return Finish(false, bestr.message);

  const Pose2 t = bestr.fit.dst_from_src;
  rep_.world_from_odom = t;
  rep_.world_from_rover = t * local_.odom_from_rover;
  rep_.covariance = bestr.fit.covariance;
  rep_.inliers = static_cast<int>(bestr.matches.size());
  rep_.rms_m = bestr.fit.rms_m;
  rep_.matches = bestr.matches;
  rep_.drift = bestr.drift;
  if (rep_.inliers < 3 + o_.min_extra_inliers)
    return Finish(false, "no consistent match: the refined pose keeps " + std::to_string(rep_.inliers) + " matches");
  return Finish(true, "");
}

bool Match(const LocalConstellation& local, const OrbitalNetwork& orbital, TripletIndex* index,
           const Eigen::Matrix3d& input_cov, const ConstellationMatchingOptions& o,
           ConstellationMatchingReport* report_out, MatchMemory* memory) {
  return Matcher(local, orbital, index, input_cov, o, memory).Run(report_out);
}

}  // namespace

namespace {

// The search and decision without the chance test.
bool Search(const LocalConstellation& local, const OrbitalNetwork& orbital, TripletIndex* index,
            const Eigen::Matrix3d& input_cov, const ConstellationMatchingOptions& o,
            ConstellationMatchingReport* report_out, MatchMemory* memory) {
  if (!o.incremental || memory == nullptr) return Match(local, orbital, index, input_cov, o, report_out, nullptr);
  ConstellationMatchingReport inc;
  const bool ok = Match(local, orbital, index, input_cov, o, &inc, memory);
  if (!ok || inc.triangles_skipped == 0 || inc.counted_hypotheses < o.whole_search_min_hypotheses) {
    if (report_out) *report_out = inc;
    return ok;
  }
  // A wide search accepts only what the search of every triangle accepts:
  // the witness of an ambiguity may be a hypothesis of any of them that
  // scored too low to be carried, and among many hypotheses a chance
  // alignment can score like the truth (docs/cm.md, Speed).
  ConstellationMatchingReport whole;
  const bool whole_ok = Match(local, orbital, index, input_cov, o, &whole, nullptr);
  whole.carried = inc.carried;
  whole.whole_search = true;
  whole.ms += inc.ms;
  if (report_out) *report_out = whole;
  return whole_ok;
}

}  // namespace

LocalConstellation Mirrored(const LocalConstellation& local, double angle) {
  Eigen::Matrix2d m;
  m << std::cos(2 * angle), std::sin(2 * angle), std::sin(2 * angle), -std::cos(2 * angle);
  const Eigen::Vector2d c = local.odom_from_rover.translation();
  LocalConstellation out = local;
  for (size_t i = 0; i < out.size(); ++i) {
    out.points[i] = c + m * (local.points[i] - c);
    out.landmarks[i].point_in_odom = c + m * (local.landmarks[i].point_in_odom - c);
  }
  for (auto& j : out.drift_jacobian) j = (m * j).eval();
  return out;
}

bool MatchConstellation(const LocalConstellation& local, const OrbitalNetwork& orbital, TripletIndex* index,
                        const Eigen::Matrix3d& input_cov, const ConstellationMatchingOptions& o,
                        ConstellationMatchingReport* report_out, MatchMemory* memory) {
  o.Check();
  if (!input_cov.allFinite()) throw Error("MatchConstellation: the input covariance is not finite");
  if (index == nullptr) throw Error("MatchConstellation: index must not be null");
  ConstellationMatchingReport rep;
  const bool ok = Search(local, orbital, index, input_cov, o, &rep, memory);
  if (!ok || o.null_searches == 0) {
    if (report_out) *report_out = rep;
    return ok;
  }
  // The chance test, on an index of its own (the mirrored networks' regions
  // are not the run's).
  const auto t0 = Clock::now();
  // The test stops at the first mirror image that reaches best - null_margin.
  ConstellationMatchingOptions no = o;
  no.null_searches = 0;
  TripletIndex null_index;
  double null_best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < o.null_searches; ++k) {
    ConstellationMatchingReport nr;
    Match(Mirrored(local, local.odom_from_rover.yaw + M_PI * k / o.null_searches), orbital, &null_index, input_cov,
          no, &nr, nullptr);
    null_best = std::max(null_best, nr.best_accept_score);
    if (null_best > rep.best_accept_score - o.null_margin) break;
  }
  rep.null_best_score = null_best;
  rep.ms += std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (rep.best_accept_score < null_best + o.null_margin) {
    rep.success = false;
    rep.message = "not above chance: best score " + Fmt("%.1f", rep.best_accept_score) + ", a mirrored network scores " +
                  Fmt("%.1f", null_best) + " (need " + Fmt("%.1f", o.null_margin) + " more)";
  }
  if (report_out) *report_out = rep;
  return rep.success;
}

}  // namespace alper::cm
