#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "alper/localizers/common/landmarks.h"

namespace alper::cm {

// The orbital landmark network (ground segment output) with a uniform grid for
// radius and nearest-neighbour queries.
class OrbitalNetwork {
 public:
  OrbitalNetwork() = default;
  // Throws alper::Error on a non-finite position or sigma_m <= 0.
  explicit OrbitalNetwork(std::vector<loc::OrbitalLandmark> landmarks, double cell_m = 2.0);

  const std::vector<loc::OrbitalLandmark>& landmarks() const { return landmarks_; }
  size_t size() const { return landmarks_.size(); }
  bool empty() const { return landmarks_.empty(); }
  const Eigen::Vector2d& point(int i) const { return points_[i]; }
  // Distinct for every network constructed in the process (a copy keeps
  // it): what the triplet index recognises its network by, where an address
  // could be reused.
  uint64_t serial() const { return serial_; }

  // Indices of the landmarks within `radius_m` of `p` (appended).
  void Near(const Eigen::Vector2d& p, double radius_m, std::vector<int>* out) const;
  // Nearest landmark within `radius_m`, or -1; its squared distance in *d2.
  // Inline: the hot path of CM's scoring (a call cost a fifth of it).
  [[gnu::always_inline]] int Nearest(const Eigen::Vector2d& p, double radius_m, double* d2) const {
    int best = -1;
    double best_d2 = radius_m * radius_m;
    if (d2) *d2 = best_d2;
    int i0, i1, j0, j1;
    if (!CellRange(p, radius_m, &i0, &i1, &j0, &j1)) return -1;
    const Eigen::Vector2d* pts = cell_points_.data();
    ForEachInCells(i0, i1, j0, j1, [&](int c) {
      const double d = (pts[c] - p).squaredNorm();
      if (d <= best_d2) {
        best_d2 = d;
        best = c;
      }
    });
    if (d2) *d2 = best_d2;
    return best < 0 ? -1 : cell_items_[best];
  }
  // Landmarks per m^2 over the bounding box of the network (0 if empty).
  double density_per_m2() const { return density_; }
  // Area (m^2) of the disk (centre, radius) inside the network's bounding
  // box: where landmarks can be, so the denominator of a local density
  // (a disk reaching past the mapped area would dilute it).
  double AreaWithin(const Eigen::Vector2d& centre, double radius_m) const;

 private:
  int CellIndex(int i, int j) const { return j * nx_ + i; }
  // f(c) for the CSR position c of every landmark in cells [i0, i1] x
  // [j0, j1], row by row (each row's cells one run of the CSR arrays).
  template <typename F>
  [[gnu::always_inline]] void ForEachInCells(int i0, int i1, int j0, int j1, F&& f) const {
    const int* start = cell_start_.data() + CellIndex(i0, j0);
    const int span = i1 - i0 + 1;
    for (int j = j0; j <= j1; ++j, start += nx_)
      for (int c = start[0], last = start[span]; c < last; ++c) f(c);
  }
  // Grid cells covering the box of half-side `radius` around p; false when
  // none. The grid starts at the network's minimum, so a box entirely below
  // or above it is empty; otherwise the clamp does floor()'s work.
  bool CellRange(const Eigen::Vector2d& p, double radius, int* i0, int* i1, int* j0, int* j1) const {
    if (landmarks_.empty()) return false;
    const double u0 = (p.x() - radius - x0_) * inv_cell_, u1 = (p.x() + radius - x0_) * inv_cell_;
    const double v0 = (p.y() - radius - y0_) * inv_cell_, v1 = (p.y() + radius - y0_) * inv_cell_;
    if (!(u1 >= 0 && v1 >= 0 && u0 < nxd_ && v0 < nyd_)) return false;
    *i0 = static_cast<int>(std::max(u0, 0.0));
    *i1 = static_cast<int>(std::min(u1, nxd_ - 1));
    *j0 = static_cast<int>(std::max(v0, 0.0));
    *j1 = static_cast<int>(std::min(v1, nyd_ - 1));
    return true;
  }
  std::vector<loc::OrbitalLandmark> landmarks_;
  uint64_t serial_ = 0;
  double cell_ = 2.0, inv_cell_ = 0.5, x0_ = 0, y0_ = 0, x1_ = 0, y1_ = 0, density_ = 0;
  int nx_ = 0, ny_ = 0;
  double nxd_ = 0, nyd_ = 0;  // nx_, ny_ (no conversion per query)
  std::vector<int> cell_start_, cell_items_;  // CSR grid, cells in row-major order
  std::vector<Eigen::Vector2d> cell_points_; // cell_items_' positions, in the same order
  std::vector<Eigen::Vector2d> points_;      // landmarks_[k].point_in_world, packed for the queries
};

struct TripletIndexOptions {
  double min_side_m = 1.0;       // shortest side of an indexed triangle (m)
  double max_side_m = 16.0;      // longest side (m): the extent of a local network
  double min_angle_deg = 12.0;   // smallest angle: near-collinear triplets match anything
  // Memory cap on the neighbour lists held (8 bytes per entry): beyond it
  // the lists built so far are dropped and built again when a query needs
  // them (so at most this plus one landmark's list).
  size_t max_entries = 6000000;
  void Check() const;
};

// A condition on the directions of a triangle's sides that a caller may add
// to a triplet query, so that the index enumerates less: the side v0 -> v1
// within an angle of the unit direction u01, the side v0 -> v2 within an
// angle of u02 (CM: the local triangle's sides under its heading gate,
// widened by how far a triangle whose sides agree can turn them). A side
// without a limit takes any direction.
struct SideCone {
  Eigen::Vector2d u01 = Eigen::Vector2d::UnitX(), u02 = Eigen::Vector2d::UnitX();
  double cos01 = -1, cos02 = -1;  // cosines of the half-angles; -1 (or less): any direction
  // The cone of the triangles whose sides are within ta, tb, tc of those of
  // the counter-clockwise triangle v (a = |v0 v1|, b = |v1 v2|,
  // c = |v2 v0|), whose angles are at least min_angle_deg, and onto which
  // the least-squares rotation of v (about the centroids, vertex to vertex)
  // turns by at most yaw_gate (rad): a side of such a triangle is turned
  // from v's by at most yaw_gate plus what its shape allows, bounded without
  // approximation (the angle at v0 by interval arithmetic on the law of
  // cosines, then the largest turn over the sides' box and that angle's
  // interval). No limit where the bound reaches pi.
  static SideCone OfRotationGate(const Eigen::Vector2d* v, double a, double b, double c, double ta, double tb,
                                 double tc, double min_angle_deg, double yaw_gate);
  // Whether v (|v|^2 = v2) is within the half-angle of cosine `cosl` of u.
  static bool Within(const Eigen::Vector2d& v, double v2, const Eigen::Vector2d& u, double cosl) {
    if (cosl <= -1) return true;
    const double d = v.dot(u), d2 = d * d, c2 = cosl * cosl * v2;
    return cosl >= 0 ? d >= 0 && d2 >= c2 : d >= 0 || d2 <= c2;
  }
};

// The orbital triangles for DARCES, indexed on their side lengths through
// their vertices: an orbital landmark's neighbours at min_side_m..max_side_m
// sorted by distance, its list, built the first time a query takes it as a
// first vertex and kept for the network (a region's lists cost more to build
// than a campaign run spends querying them: most landmarks of the region are
// never a first vertex). The triangles are those of the landmarks of a region
// of interest, which also gives the density. A query
// for a local triangle (sides a = |v0 v1|, b = |v1 v2|, c = |v2 v0|, each
// vertex with its own search window) takes each orbital landmark p in v0's
// window, binary-searches p's list for the q at a +- ta and the r at c +- tc,
// and checks |q r| against b: its cost is the window's landmarks times the
// answers per landmark, whatever the density (a table of every triangle of
// the region would hold ~n k^2 entries for k neighbours: 40 M on one rock per
// 4 m^2).
class TripletIndex {
 public:
  // The region of interest: the landmarks within `roi_radius_m` of
  // `roi_centre`, among which the queries' triangles have their vertices.
  // Cheap (the lists built on the same network with the same sides are
  // kept); `network` must outlive the index's use of it.
  void SetRegion(const OrbitalNetwork& network, const Eigen::Vector2d& roi_centre, double roi_radius_m,
                 const TripletIndexOptions& options);

  // Calls visit(v0, v1, v2) for every counter-clockwise triangle of indexed
  // landmarks that meets the shape rules, with |v0 v1| within ta of a,
  // |v1 v2| within tb of b, |v2 v0| within tc of c, vertex e within
  // window_r[e] of window[e], and its sides in `cone`. Deterministic order.
  template <typename Visit>
  void Query(double a, double b, double c, double ta, double tb, double tc, const Eigen::Vector2d* window,
             const double* window_r, const SideCone& cone, Visit&& visit) {
    const SideBounds s = Bounds(a, b, c, ta, tb, tc);
    if (!built_ || num_landmarks_ < 3 || s.empty) return;
    first_.clear();
    network_->Near(window[0], window_r[0], &first_);
    Enumerate(first_, s, window, window_r, cone, [&](int p, int q, int r, float, float) { visit(p, q, r); });
  }
  // Whether Query(a, b, c, ta, tb, tc, window, window_r, cone, ...) visits
  // the triangle (p, q, r), by the tests of its enumeration.
  bool Admits(double a, double b, double c, double ta, double tb, double tc, const Eigen::Vector2d* window,
              const double* window_r, const SideCone& cone, int p, int q, int r) const;
  // The same visits as Query, through a cache of wider queries: a caller
  // that asks for nearly the same triangle again and again (CM: the same
  // local triangle at every estimation attempt of a run, its windows and
  // tolerances a little wider each time) names it by `key`. A query inside
  // the cached one of its key (each window inside the cached window, each
  // side interval inside the cached interval, each side's cone inside the
  // cached cone) is answered by filtering the
  // cached triplets with the tests the enumeration applies, in the order it
  // visits them; otherwise a query widened by kWidening is enumerated and
  // cached under the key first. The key only finds a
  // candidate entry: containment decides, so a reused key cannot give a
  // wrong answer. An entry also remembers the region it was enumerated in,
  // so it serves after a SetRegion() on the same network (same options) only
  // for windows inside that region; another network or options empty it.
  template <typename Visit>
  void QueryCached(uint64_t key, double a, double b, double c, double ta, double tb, double tc,
                   const Eigen::Vector2d* window, const double* window_r, const SideCone& cone, Visit&& visit);
  // Off: QueryCached enumerates every query as Query does (and caches
  // nothing): the reference the cache is checked against.
  void set_caching(bool on) {
    caching_ = on;
    cache_.clear();
    cached_triplets_ = 0;
  }
  struct CacheStats {
    long long hits = 0, misses = 0;
  };
  const CacheStats& cache_stats() const { return cache_stats_; }
  size_t cached_triplets() const { return cached_triplets_; }

  // Neighbour entries held (the lists built so far).
  size_t size() const { return entries_.size(); }
  int num_landmarks() const { return num_landmarks_; }
  // Indexed landmarks per m^2 of the region inside the network's bounding
  // box (OrbitalNetwork::AreaWithin; at least 1 m^2).
  double density_per_m2() const { return density_; }
  const Eigen::Vector2d& roi_centre() const { return roi_centre_; }
  double roi_radius_m() const { return roi_radius_m_; }

 private:
  struct Entry {
    float d;    // distance (m)
    int32_t k;  // neighbour
  };
  const OrbitalNetwork* network_ = nullptr;
  uint64_t network_serial_ = 0;  // OrbitalNetwork::serial(): 0 = none
  std::vector<char> in_roi_;        // per network landmark
  // A landmark's list: entries_[begin, end), by distance then index;
  // metre_start_[metre + m] is its first entry at m metres or more (m <
  // metres_, past max_side_m), where the search for a distance starts
  // instead of a binary search.
  struct List {
    uint32_t begin = 0, end = 0, metre = kNotBuilt;
  };
  static constexpr uint32_t kNotBuilt = 0xffffffffu;
  std::vector<List> lists_;         // per network landmark
  std::vector<Entry> entries_;
  std::vector<uint32_t> metre_start_;
  int metres_ = 0;
  double max_side_m_ = 0;
  size_t max_entries_ = 0;
  std::vector<int> near_, first_;   // scratch of EnsureList, of the queries' first vertices
  // Landmark k's list, built if needed (entries_ may move: take pointers
  // after the call).
  const List& EnsureList(int k);
  void DropLists();
  // The first entry of list l at distance >= d.
  const Entry* LowerBound(const List& l, float d) const {
    const Entry* last = entries_.data() + l.end;
    const int m = d > 0 ? static_cast<int>(d) : 0;
    if (m >= metres_) return last;
    const Entry* e = entries_.data() + metre_start_[l.metre + m];
    while (e != last && e->d < d) ++e;
    return e;
  }
  // Enumerate's third vertices of a first vertex p (a scratch).
  struct Third {
    int k;
    float d;
    Eigen::Vector2d v;  // p -> r
    double dv2;
  };
  std::vector<Third> thirds_;
  // A query's side intervals as the enumeration compares them (float
  // distances of the lists for the sides at v0, squared doubles for the
  // third side, clipped to the indexed sides).
  struct SideBounds {
    float alo = 0, ahi = 0, clo = 0, chi = 0;
    double blo2 = 0, bhi2 = 0;
    bool empty = true;
  };
  SideBounds Bounds(double a, double b, double c, double ta, double tb, double tc) const {
    SideBounds s;
    s.alo = static_cast<float>(a - ta), s.ahi = static_cast<float>(a + ta);
    s.clo = static_cast<float>(c - tc), s.chi = static_cast<float>(c + tc);
    const double blo = std::max(std::sqrt(min_side2_), b - tb), bhi = std::min(std::sqrt(max_side2_), b + tb);
    s.empty = !(s.alo <= s.ahi && s.clo <= s.chi && blo <= bhi);
    s.blo2 = blo * blo, s.bhi2 = bhi * bhi;
    return s;
  }
  // visit(p, q, r, |p q|, |p r|) for the triangles of the query, p from
  // `first_vertices` in its order, then q and r in list order.
  template <typename Visit>
  void Enumerate(const std::vector<int>& first_vertices, const SideBounds& s, const Eigen::Vector2d* window,
                 const double* window_r, const SideCone& cone, Visit&& visit);
  struct CachedTriplet {
    int p, q, r;
    float dq, dr;  // |p q|, |p r| as the lists hold them
  };
  // How a cached query is widened: tolerance t -> t * factor + add_m, window
  // radius r -> r * factor + add_m, a cone's half-angle h -> h * factor +
  // add_rad (docs/cm.md, Speed: wider or narrower margins cost more).
  struct Widening {
    double tolerance_factor, tolerance_add_m, window_factor, window_add_m, cone_factor, cone_add_rad;
  };
  static constexpr Widening kWidening = {1.1, 0.02, 1.08, 0.2, 1.1, 0.035};
  struct CachedQuery {
    SideBounds s;
    Eigen::Vector2d window[3];
    double window_r[3] = {0, 0, 0};
    SideCone cone;
    Eigen::Vector2d roi_centre = Eigen::Vector2d::Zero();  // the region it was enumerated in
    double roi_radius_m = 0;
    std::vector<CachedTriplet> triplets;  // in enumeration order
    bool too_wide = false;                // more than kMaxQueryTriplets: none held
  };
  // Beyond either the cache starts afresh: entries of landmarks long gone
  // pile up along a traverse, and a wide window's triangle holds thousands
  // of triplets (2 M of them: 40 MB).
  // One query of a field far denser than any the matching budgets for (60 k
  // rocks on 80 m x 80 m) holds 1e8 triplets: beyond kMaxQueryTriplets a
  // query is not cached.
  static constexpr size_t kMaxCachedQueries = 8192, kMaxCachedTriplets = 2000000, kMaxQueryTriplets = 500000;
  std::unordered_map<uint64_t, CachedQuery> cache_;
  size_t cached_triplets_ = 0;
  bool caching_ = true;
  CacheStats cache_stats_;
  double min_side2_ = 0, max_side2_ = 0, cos2_min_ = 1;
  double density_ = 0;
  int num_landmarks_ = 0;
  bool built_ = false;  // a region was set
  Eigen::Vector2d roi_centre_ = Eigen::Vector2d::Zero();
  double roi_radius_m_ = 0;
};

template <typename Visit>
void TripletIndex::Enumerate(const std::vector<int>& first_vertices, const SideBounds& s,
                             const Eigen::Vector2d* window, const double* window_r, const SideCone& cone,
                             Visit&& visit) {
  const OrbitalNetwork& net = *network_;
  const double w1 = window_r[1] * window_r[1], w2 = window_r[2] * window_r[2];
  const float alo = s.alo, ahi = s.ahi, clo = s.clo, chi = s.chi;
  const double blo2 = s.blo2, bhi2 = s.bhi2;
  // The angle at a vertex is at least min_angle when the dot product of its
  // two sides is at most cos(min_angle) times their lengths' product; on
  // squared lengths, without square roots.
  auto angle_ok = [&](double dot, double l2a, double l2b) { return dot <= 0 || dot * dot <= cos2_min_ * l2a * l2b; };
  std::vector<Third>& thirds = thirds_;
  for (const int p : first_vertices) {
    if (!in_roi_[p]) continue;
    const List& list = EnsureList(p);
    const Eigen::Vector2d& pp = net.point(p);
    const Entry* last = entries_.data() + list.end;
    // The third vertices at c +- tc from p inside their window, once per p.
    thirds.clear();
    for (const Entry* er = LowerBound(list, clo); er != last && er->d <= chi; ++er) {
      const Eigen::Vector2d& pr = net.point(er->k);
      if ((pr - window[2]).squaredNorm() > w2 || !in_roi_[er->k]) continue;
      const Eigen::Vector2d v = pr - pp;
      const double dv2 = v.squaredNorm();
      if (SideCone::Within(v, dv2, cone.u02, cone.cos02)) thirds.push_back({er->k, er->d, v, dv2});
    }
    if (thirds.empty()) continue;
    for (const Entry* eq = LowerBound(list, alo); eq != last && eq->d <= ahi; ++eq) {
      const Eigen::Vector2d& pq = net.point(eq->k);
      if ((pq - window[1]).squaredNorm() > w1 || !in_roi_[eq->k]) continue;
      const Eigen::Vector2d u = pq - pp;
      const double du2 = u.squaredNorm();
      if (!SideCone::Within(u, du2, cone.u01, cone.cos01)) continue;
      for (const Third& t : thirds) {
        if (u.x() * t.v.y() - u.y() * t.v.x() <= 0) continue;  // counter-clockwise p, q, r only
        const Eigen::Vector2d w = t.v - u;                      // q -> r
        const double dw2 = w.squaredNorm();
        if (dw2 < blo2 || dw2 > bhi2) continue;
        if (!angle_ok(u.dot(t.v), du2, t.dv2) || !angle_ok(-u.dot(w), du2, dw2) || !angle_ok(t.v.dot(w), t.dv2, dw2))
          continue;
        visit(p, eq->k, t.k, eq->d, t.d);
      }
    }
  }
}

template <typename Visit>
void TripletIndex::QueryCached(uint64_t key, double a, double b, double c, double ta, double tb, double tc,
                               const Eigen::Vector2d* window, const double* window_r, const SideCone& cone,
                               Visit&& visit) {
  const SideBounds s = Bounds(a, b, c, ta, tb, tc);
  if (!built_ || num_landmarks_ < 3 || s.empty) return;
  if (!caching_) return Query(a, b, c, ta, tb, tc, window, window_r, cone, visit);
  // A window is inside the cached one with a micrometre to spare, so that
  // no rounding of the squared distances can admit a landmark the cached
  // enumeration left out.
  auto inside = [&](const CachedQuery& e) {
    if (s.alo < e.s.alo || s.ahi > e.s.ahi || s.clo < e.s.clo || s.chi > e.s.chi || s.blo2 < e.s.blo2 ||
        s.bhi2 > e.s.bhi2)
      return false;
    for (int v = 0; v < 3; ++v)
      if ((window[v] - e.window[v]).norm() + window_r[v] > e.window_r[v] - 1e-6 ||
          (window[v] - e.roi_centre).norm() + window_r[v] > e.roi_radius_m - 1e-6)
        return false;
    // A side's cone (half-angle h) inside the cached one (H): the angle
    // between their directions at most H - h, on cosines.
    auto cone_inside = [](const Eigen::Vector2d& u, double cosl, const Eigen::Vector2d& cu, double ccos) {
      if (ccos <= -1) return true;
      if (cosl <= -1 || cosl < ccos) return false;
      return u.dot(cu) >= ccos * cosl + std::sqrt((1 - ccos * ccos) * (1 - cosl * cosl)) + 1e-9;
    };
    return cone_inside(cone.u01, cone.cos01, e.cone.u01, e.cone.cos01) &&
           cone_inside(cone.u02, cone.cos02, e.cone.u02, e.cone.cos02);
  };
  auto it = cache_.find(key);
  if (it != cache_.end() && inside(it->second)) {
    ++cache_stats_.hits;
    if (it->second.too_wide) return Query(a, b, c, ta, tb, tc, window, window_r, cone, visit);
  } else {
    ++cache_stats_.misses;
    if (it != cache_.end()) cached_triplets_ -= it->second.triplets.size();
    if (cache_.size() >= kMaxCachedQueries || cached_triplets_ >= kMaxCachedTriplets) {
      cache_.clear();
      cached_triplets_ = 0;
      it = cache_.end();
    }
    if (it == cache_.end()) it = cache_.emplace(key, CachedQuery()).first;
    CachedQuery& e = it->second;
    const Widening& wd = kWidening;
    const double tf = wd.tolerance_factor, ta_m = wd.tolerance_add_m;
    e.s = Bounds(a, b, c, ta * tf + ta_m, tb * tf + ta_m, tc * tf + ta_m);
    for (int v = 0; v < 3; ++v) {
      e.window[v] = window[v];
      e.window_r[v] = window_r[v] * wd.window_factor + wd.window_add_m;
    }
    e.cone = cone;
    auto widen = [&](double* cosl) {
      const double h = *cosl <= -1 ? M_PI : std::acos(*cosl) * wd.cone_factor + wd.cone_add_rad;
      *cosl = h < M_PI ? std::cos(h) : -1;
    };
    widen(&e.cone.cos01), widen(&e.cone.cos02);
    e.roi_centre = roi_centre_;
    e.roi_radius_m = roi_radius_m_;
    e.triplets.clear();
    first_.clear();
    network_->Near(e.window[0], e.window_r[0], &first_);
    bool overflow = false;
    Enumerate(first_, e.s, e.window, e.window_r, e.cone, [&](int p, int q, int r, float dq, float dr) {
      if (e.triplets.size() < kMaxQueryTriplets)
        e.triplets.push_back({p, q, r, dq, dr});
      else
        overflow = true;
    });
    if (overflow) {  // too wide to keep: answered as Query answers it, and so are the queries inside it
      std::vector<CachedTriplet>().swap(e.triplets);
      e.too_wide = true;
      return Query(a, b, c, ta, tb, tc, window, window_r, cone, visit);
    }
    e.too_wide = false;
    cached_triplets_ += e.triplets.size();
  }
  // The exact query's tests on the cached triplets (shape and orientation
  // do not depend on the query): p in v0's window as OrbitalNetwork::Near
  // tests it, the list distances against the float intervals, q and r in
  // their windows, the third side against its squared interval.
  const OrbitalNetwork& net = *network_;
  const double w0 = window_r[0] * window_r[0], w1 = window_r[1] * window_r[1], w2 = window_r[2] * window_r[2];
  for (const CachedTriplet& t : it->second.triplets) {
    if (t.dq < s.alo || t.dq > s.ahi || t.dr < s.clo || t.dr > s.chi) continue;
    // In this index's region (set again since, it may have moved).
    if (!in_roi_[t.p] || !in_roi_[t.q] || !in_roi_[t.r]) continue;
    const Eigen::Vector2d& pp = net.point(t.p);
    const Eigen::Vector2d& pq = net.point(t.q);
    const Eigen::Vector2d& pr = net.point(t.r);
    if ((pp - window[0]).squaredNorm() > w0 || (pq - window[1]).squaredNorm() > w1 ||
        (pr - window[2]).squaredNorm() > w2)
      continue;
    const Eigen::Vector2d u = pq - pp, v = pr - pp;
    const double dw2 = (v - u).squaredNorm();
    if (dw2 < s.blo2 || dw2 > s.bhi2) continue;
    if (!SideCone::Within(u, u.squaredNorm(), cone.u01, cone.cos01) ||
        !SideCone::Within(v, v.squaredNorm(), cone.u02, cone.cos02))
      continue;
    visit(t.p, t.q, t.r);
  }
}

}  // namespace alper::cm
