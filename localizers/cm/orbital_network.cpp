#include "localizers/cm/orbital_network.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "core/error.h"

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
}

void OrbitalNetwork::Near(const Eigen::Vector2d& p, double radius, std::vector<int>* out) const {
  int i0, i1, j0, j1;
  if (!CellRange(p, radius, &i0, &i1, &j0, &j1)) return;
  const double r2 = radius * radius;
  for (int j = j0; j <= j1; ++j)
    for (int c = cell_start_[CellIndex(i0, j)]; c < cell_start_[CellIndex(i1, j) + 1]; ++c) {
      const int k = cell_items_[c];
      if ((points_[k] - p).squaredNorm() <= r2) out->push_back(k);
    }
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

bool TripletIndex::Admits(double a, double b, double c, double ta, double tb, double tc,
                          const Eigen::Vector2d* window, const double* window_r, int p, int q, int r) const {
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
