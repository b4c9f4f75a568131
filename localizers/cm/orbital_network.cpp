#include "alper/localizers/cm/orbital_network.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <complex>
#include <limits>

#include "alper/core/error.h"

namespace alper::cm {

OrbitalNetwork::OrbitalNetwork(std::vector<loc::OrbitalLandmark> landmarks, double cell_m)
    : landmarks_(std::move(landmarks)), cell_(cell_m), inv_cell_(1.0 / cell_m) {
  static std::atomic<uint64_t> next_serial{1};
  serial_ = next_serial++;
  if (!(cell_m > 0)) throw Error("OrbitalNetwork: cell_m must be > 0, got " + std::to_string(cell_m));
  if (landmarks_.empty()) return;
  Eigen::Vector2d mn = landmarks_[0].point_in_world, mx = mn;
  for (const auto& l : landmarks_) {
    if (!l.point_in_world.allFinite())
      throw Error("OrbitalNetwork: landmark " + std::to_string(l.id) + " has a non-finite position");
    if (!(l.sigma_m > 0))
      throw Error("OrbitalNetwork: landmark " + std::to_string(l.id) + " has sigma_m <= 0");
    mn = mn.cwiseMin(l.point_in_world);
    mx = mx.cwiseMax(l.point_in_world);
  }
  x0_ = mn.x();
  y0_ = mn.y();
  x1_ = mx.x();
  y1_ = mx.y();
  nx_ = static_cast<int>((mx.x() - x0_) * inv_cell_) + 1;
  ny_ = static_cast<int>((mx.y() - y0_) * inv_cell_) + 1;
  nxd_ = nx_;
  nyd_ = ny_;
  if (static_cast<double>(nx_) * ny_ > 5e7)
    throw Error("OrbitalNetwork: the network spans too large an area for a " + std::to_string(cell_m) +
                " m grid");
  const double area = std::max(1.0, (mx.x() - mn.x()) * (mx.y() - mn.y()));
  density_ = landmarks_.size() / area;
  cell_start_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);
  std::vector<int> cell_of(landmarks_.size());
  for (size_t k = 0; k < landmarks_.size(); ++k) {
    // (times the inverse, as the queries: the same monotone rounding)
    const int i = static_cast<int>((landmarks_[k].point_in_world.x() - x0_) * inv_cell_);
    const int j = static_cast<int>((landmarks_[k].point_in_world.y() - y0_) * inv_cell_);
    cell_of[k] = CellIndex(std::min(i, nx_ - 1), std::min(j, ny_ - 1));
    ++cell_start_[cell_of[k] + 1];
  }
  for (size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  cell_items_.resize(landmarks_.size());
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (size_t k = 0; k < landmarks_.size(); ++k) cell_items_[fill[cell_of[k]]++] = static_cast<int>(k);
  points_.reserve(landmarks_.size());
  for (const auto& l : landmarks_) points_.push_back(l.point_in_world);
  cell_points_.reserve(landmarks_.size());
  for (const int k : cell_items_) cell_points_.push_back(points_[k]);
}

void OrbitalNetwork::Near(const Eigen::Vector2d& p, double radius, std::vector<int>* out) const {
  int i0, i1, j0, j1;
  if (!CellRange(p, radius, &i0, &i1, &j0, &j1)) return;
  const double r2 = radius * radius;
  ForEachInCells(i0, i1, j0, j1, [&](int c) {
    if ((cell_points_[c] - p).squaredNorm() <= r2) out->push_back(cell_items_[c]);
  });
}

double OrbitalNetwork::AreaWithin(const Eigen::Vector2d& c, double r) const {
  if (landmarks_.empty() || !(r > 0)) return 0;
  // Strips across x: the chord of the disk clipped to [y0, y1], midpoint
  // rule (error well under 1 % for 256 strips).
  const double xa = std::max(x0_, c.x() - r), xb = std::min(x1_, c.x() + r);
  if (!(xb > xa)) return 0;
  const int strips = 256;
  const double w = (xb - xa) / strips;
  double area = 0;
  for (int i = 0; i < strips; ++i) {
    const double dx = xa + (i + 0.5) * w - c.x();
    const double h = std::sqrt(std::max(0.0, r * r - dx * dx));
    area += std::max(0.0, std::min(y1_, c.y() + h) - std::max(y0_, c.y() - h)) * w;
  }
  return area;
}

void TripletIndexOptions::Check() const {
  if (!(min_side_m >= 0)) throw Error("TripletIndexOptions: min_side_m must be >= 0");
  if (!(max_side_m > min_side_m)) throw Error("TripletIndexOptions: max_side_m must be > min_side_m");
  if (!(min_angle_deg >= 0 && min_angle_deg < 60))
    throw Error("TripletIndexOptions: min_angle_deg must be in [0, 60)");
  if (max_entries < 2) throw Error("TripletIndexOptions: max_entries must be >= 2");
}

void TripletIndex::SetRegion(const OrbitalNetwork& net, const Eigen::Vector2d& roi_centre, double roi_radius,
                             const TripletIndexOptions& o) {
  o.Check();
  const double cos_min = std::cos(o.min_angle_deg * M_PI / 180.0);
  // The lists hold landmark indices at the sides' distances; the cached
  // queries hold indices and the shape rules' verdicts.
  const bool same_lists = network_serial_ == net.serial() && min_side2_ == o.min_side_m * o.min_side_m &&
                          max_side2_ == o.max_side_m * o.max_side_m;
  if (!same_lists || cos2_min_ != cos_min * cos_min) {
    cache_.clear();
    cached_triplets_ = 0;
  }
  network_ = &net;
  network_serial_ = net.serial();
  roi_centre_ = roi_centre;
  roi_radius_m_ = roi_radius;
  min_side2_ = o.min_side_m * o.min_side_m;
  max_side2_ = o.max_side_m * o.max_side_m;
  cos2_min_ = cos_min * cos_min;
  max_side_m_ = o.max_side_m;
  max_entries_ = o.max_entries;
  if (!same_lists || lists_.size() != net.size()) {
    metres_ = static_cast<int>(std::ceil(o.max_side_m)) + 1;
    lists_.assign(net.size(), List());
    DropLists();
  }
  near_.clear();
  net.Near(roi_centre, roi_radius, &near_);
  num_landmarks_ = static_cast<int>(near_.size());
  density_ = std::max(num_landmarks_, 1) / std::max(net.AreaWithin(roi_centre, roi_radius), 1.0);
  in_roi_.assign(net.size(), 0);
  for (int k : near_) in_roi_[k] = 1;
  built_ = true;
}

namespace {

using Complex = std::complex<double>;

// The range of Re(g rho w) over rho in [rlo, rhi] and the unit w on the arc
// from w_lo to w_hi (counter-clockwise if ccw, shorter than a half-turn):
// linear in rho, so at its ends; along the arc at its ends or where g w is
// real.
std::pair<double, double> LinearRange(Complex g, double rlo, double rhi, Complex w_lo, Complex w_hi, bool ccw) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  auto at = [&](const Complex& w) {
    const double x = (g * w).real();
    for (const double r : {rlo, rhi}) lo = std::min(lo, r * x), hi = std::max(hi, r * x);
  };
  auto cross = [](const Complex& a, const Complex& b) { return a.real() * b.imag() - a.imag() * b.real(); };
  at(w_lo), at(w_hi);
  const double ag = std::abs(g);
  if (ag > 0)
    for (const Complex w : {std::conj(g) / ag, -std::conj(g) / ag})
      if (ccw ? cross(w_lo, w) >= 0 && cross(w, w_hi) >= 0 : cross(w_lo, w) <= 0 && cross(w, w_hi) <= 0) at(w);
  return {lo, hi};
}

// The range of (a^2 + c^2 - b^2) / (2 a c), the cosine of the angle between
// the sides a and c, over a box of sides: decreasing in b, and in a (or c)
// stationary only where a^2 = c^2 + b^2 (or c^2 = a^2 + b^2), so at the
// corners or at those points of the box's edges.
std::pair<double, double> CosineRange(double alo, double ahi, double blo, double bhi, double clo, double chi) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  auto at = [&](double a, double b, double c) {
    const double x = (a * a + c * c - b * b) / (2 * a * c);
    lo = std::min(lo, x), hi = std::max(hi, x);
  };
  for (const double b : {blo, bhi}) {
    for (const double a : {alo, ahi}) {
      for (const double c : {clo, chi}) at(a, b, c);
      const double cs = std::sqrt(std::max(a * a - b * b, 0.0));
      if (cs >= clo && cs <= chi) at(a, b, cs);
    }
    for (const double c : {clo, chi}) {
      const double as = std::sqrt(std::max(c * c - b * b, 0.0));
      if (as >= alo && as <= ahi) at(as, b, c);
    }
  }
  return {lo, hi};
}

}  // namespace

SideCone SideCone::OfRotationGate(const Eigen::Vector2d* v, double a, double b, double c, double ta, double tb,
                                  double tc, double min_angle_deg, double yaw_gate) {
  SideCone cone;
  if (!(yaw_gate < M_PI)) return cone;
  // The lists' float distances, and rounding.
  ta += 1e-3, tb += 1e-3, tc += 1e-3;
  const double min_angle = min_angle_deg * M_PI / 180;
  const double alo = std::max(a - ta, 1e-9), ahi = a + ta, blo = std::max(b - tb, 0.0), bhi = b + tb;
  const double clo = std::max(c - tc, 1e-9), chi = c + tc;
  // The angle at v0 of a matching triangle, whose other angles are at least
  // min_angle too.
  const auto [cos_lo, cos_hi] = CosineRange(alo, ahi, blo, bhi, clo, chi);
  const double cmin = std::max(cos_lo, std::cos(M_PI - 2 * min_angle)), cmax = std::min(cos_hi, std::cos(min_angle));
  if (!(cmin <= cmax)) return cone;
  // e^(i angle) at the angle's ends.
  const Complex e_lo(cmax, std::sqrt(1 - cmax * cmax)), e_hi(cmin, std::sqrt(1 - cmin * cmin));
  const Complex p0(v[0].x(), v[0].y()), p1(v[1].x(), v[1].y()), p2(v[2].x(), v[2].y());
  // The rotation onto a triangle w whose side from w0 to w_e lies along v's
  // side v0 -> v_e: arg z, z = sum conj(arm_j) w_j with arm_j v's vertices
  // about their centroid, in the frame of that side (v0 = w0 = 0, the side
  // along x). With w_e = len + d and the third vertex w_apex = rho u, u the
  // unit vector at the angle at v0 (counter-clockwise from the side v0 ->
  // v1, clockwise from v0 -> v2), z = conj(arm_e) (len + d) + conj(arm_apex)
  // rho u: its real part bounded below and its imaginary part's size above,
  // each over the box (d, rho, angle).
  auto turn = [&](const Complex& side, int e, int apex, double len, double tlen, double rlo, double rhi, bool ccw) {
    const Complex to_frame = std::conj(side) / std::abs(side);
    const Complex q[3] = {Complex(0, 0), (p1 - p0) * to_frame, (p2 - p0) * to_frame};
    const Complex centroid = (q[0] + q[1] + q[2]) / 3.0;
    const Complex ce = std::conj(q[e] - centroid), ca = std::conj(q[apex] - centroid);
    const Complex k = ce * len;
    const Complex w_lo = ccw ? e_lo : std::conj(e_lo), w_hi = ccw ? e_hi : std::conj(e_hi);
    const auto [im_lo, im_hi] = LinearRange(Complex(0, -1) * ca, rlo, rhi, w_lo, w_hi, ccw);  // Re(-i x) = Im x
    const double re_lo = LinearRange(ca, rlo, rhi, w_lo, w_hi, ccw).first;
    const double im = std::max(std::abs(k.imag() + im_lo), std::abs(k.imag() + im_hi)) + std::abs(ce.imag()) * tlen;
    const double re = k.real() + re_lo - std::abs(ce.real()) * tlen;
    return re > 0 ? std::atan2(im, re) + 1e-3 : std::numeric_limits<double>::infinity();
  };
  // Side v0 -> v1: v2 at (c', angle) counter-clockwise; side v0 -> v2: v1 at
  // (a', angle) clockwise.
  const double turn01 = turn(p1 - p0, 1, 2, a, ta, clo, chi, true);
  const double turn02 = turn(p2 - p0, 2, 1, c, tc, alo, ahi, false);
  if (yaw_gate + turn01 < M_PI) cone.u01 = (v[1] - v[0]).normalized(), cone.cos01 = std::cos(yaw_gate + turn01);
  if (yaw_gate + turn02 < M_PI) cone.u02 = (v[2] - v[0]).normalized(), cone.cos02 = std::cos(yaw_gate + turn02);
  return cone;
}

bool TripletIndex::Admits(double a, double b, double c, double ta, double tb, double tc,
                          const Eigen::Vector2d* window, const double* window_r, const SideCone& cone, int p, int q,
                          int r) const {
  const SideBounds s = Bounds(a, b, c, ta, tb, tc);
  if (!built_ || num_landmarks_ < 3 || s.empty || !in_roi_[p] || !in_roi_[q] || !in_roi_[r]) return false;
  const OrbitalNetwork& net = *network_;
  const int v[3] = {p, q, r};
  for (int e = 0; e < 3; ++e)
    if ((net.point(v[e]) - window[e]).squaredNorm() > window_r[e] * window_r[e]) return false;
  // q and r as entries of p's list (EnsureList) inside the side intervals.
  const double max_side2 = max_side_m_ * max_side_m_;
  auto listed = [&](int k, float lo, float hi) {
    const double d2 = (net.point(k) - net.point(p)).squaredNorm();
    if (k == p || d2 < min_side2_ || d2 > max_side2) return false;
    const float d = static_cast<float>(std::sqrt(d2));
    return d >= lo && d <= hi;
  };
  if (!listed(q, s.alo, s.ahi) || !listed(r, s.clo, s.chi)) return false;
  // Enumerate's tests on the triangle, written again: shared as an inline
  // function they cost its inner loop 1.3 % more instructions per campaign
  // run (gcc 12, -O2).
  const Eigen::Vector2d u = net.point(q) - net.point(p), tv = net.point(r) - net.point(p), w = tv - u;
  if (u.x() * tv.y() - u.y() * tv.x() <= 0) return false;
  const double du2 = u.squaredNorm(), dv2 = tv.squaredNorm(), dw2 = w.squaredNorm();
  if (dw2 < s.blo2 || dw2 > s.bhi2) return false;
  if (!SideCone::Within(u, du2, cone.u01, cone.cos01) || !SideCone::Within(tv, dv2, cone.u02, cone.cos02)) return false;
  auto angle_ok = [&](double dot, double l2a, double l2b) { return dot <= 0 || dot * dot <= cos2_min_ * l2a * l2b; };
  return angle_ok(u.dot(tv), du2, dv2) && angle_ok(-u.dot(w), du2, dw2) && angle_ok(tv.dot(w), dv2, dw2);
}

void TripletIndex::DropLists() {
  for (List& l : lists_) l = List();
  entries_.clear();
  metre_start_.clear();
}

const TripletIndex::List& TripletIndex::EnsureList(int k) {
  if (lists_[k].metre != kNotBuilt) return lists_[k];
  const OrbitalNetwork& net = *network_;
  near_.clear();
  net.Near(net.point(k), max_side_m_, &near_);
  if (entries_.size() + near_.size() > max_entries_) DropLists();
  List& l = lists_[k];
  l.begin = static_cast<uint32_t>(entries_.size());
  for (int j : near_) {
    const double d2 = (net.point(j) - net.point(k)).squaredNorm();
    if (j == k || d2 < min_side2_) continue;
    entries_.push_back({static_cast<float>(std::sqrt(d2)), j});
  }
  l.end = static_cast<uint32_t>(entries_.size());
  std::sort(entries_.begin() + l.begin, entries_.end(),
            [](const Entry& x, const Entry& y) { return x.d < y.d || (x.d == y.d && x.k < y.k); });
  // Where each metre of the list starts (entries with d >= m).
  l.metre = static_cast<uint32_t>(metre_start_.size());
  uint32_t e = l.begin;
  for (int m = 0; m < metres_; ++m) {
    while (e < l.end && entries_[e].d < static_cast<float>(m)) ++e;
    metre_start_.push_back(e);
  }
  return l;
}

}  // namespace alper::cm
