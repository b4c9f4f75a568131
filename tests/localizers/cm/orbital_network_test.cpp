#include "alper/localizers/cm/orbital_network.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/rng.h"

namespace alper::cm {
namespace {

std::vector<loc::OrbitalLandmark> RandomNetwork(Rng& rng, int n, double half) {
  std::vector<loc::OrbitalLandmark> l;
  for (int i = 0; i < n; ++i) l.push_back({i, {rng.Uniform(-half, half), rng.Uniform(-half, half)}, 0.25});
  return l;
}

TEST(OrbitalNetwork, NearAndNearestAgreeWithBruteForce) {
  Rng rng(4);
  const OrbitalNetwork net(RandomNetwork(rng, 500, 40));
  for (int q = 0; q < 200; ++q) {
    const Eigen::Vector2d p(rng.Uniform(-45, 45), rng.Uniform(-45, 45));
    const double r = rng.Uniform(0.1, 6);
    std::vector<int> got;
    net.Near(p, r, &got);
    std::set<int> want;
    int nearest = -1;
    double nd = r * r;
    for (int i = 0; i < 500; ++i) {
      const double d2 = (net.point(i) - p).squaredNorm();
      if (d2 <= r * r) want.insert(i);
      if (d2 <= nd) { nd = d2; nearest = i; }
    }
    EXPECT_EQ(std::set<int>(got.begin(), got.end()), want);
    double d2 = 0;
    EXPECT_EQ(net.Nearest(p, r, &d2), nearest);
  }
  EXPECT_NEAR(net.density_per_m2(), 500 / (80.0 * 80.0), 0.02);  // bounding box ~ the square
  EXPECT_THROW(OrbitalNetwork({{1, {NAN, 0}, 0.2}}), Error);
  const OrbitalNetwork empty;
  double d2;
  EXPECT_EQ(empty.Nearest({0, 0}, 5, &d2), -1);
}

// The density's denominator: a disk inside the network's box, on its corner,
// astride an edge, outside it.
TEST(OrbitalNetwork, AreaWithinTheBoundingBox) {
  std::vector<loc::OrbitalLandmark> corners = {{0, {-50, -50}, 0.25}, {1, {50, 50}, 0.25}};
  const OrbitalNetwork net(corners);
  EXPECT_NEAR(net.AreaWithin({0, 0}, 10), M_PI * 100, 0.5);
  EXPECT_NEAR(net.AreaWithin({50, 50}, 10), M_PI * 100 / 4, 0.5);
  EXPECT_NEAR(net.AreaWithin({50, 0}, 10), M_PI * 100 / 2, 0.5);
  EXPECT_NEAR(net.AreaWithin({0, 0}, 200), 100.0 * 100.0, 1.0);
  EXPECT_EQ(net.AreaWithin({200, 0}, 10), 0.0);
  EXPECT_EQ(OrbitalNetwork().AreaWithin({0, 0}, 10), 0.0);
}

// A region reaching far past the mapped area: the index's density is the
// network's, not the landmarks spread over the whole disk.
TEST(TripletIndex, DensityIsOverTheMappedPart) {
  Rng rng(5);
  const OrbitalNetwork net(RandomNetwork(rng, 1000, 25));  // 1000 in 50 m x 50 m: 0.4 per m^2
  TripletIndex index;
  index.SetRegion(net, {20, 0}, 80, TripletIndexOptions());
  EXPECT_NEAR(index.density_per_m2(), 0.4, 0.02);
  index.SetRegion(net, {0, 0}, 10, TripletIndexOptions());
  EXPECT_NEAR(index.density_per_m2(), 0.4, 0.08);  // ~125 landmarks: Poisson noise
}

// The index returns exactly the triangles a scan of all triplets finds
// (counter-clockwise, every rotation, shape rules, vertex windows).
TEST(TripletIndex, QueriesMatchAScanOfAllTriplets) {
  Rng rng(9);
  const OrbitalNetwork net(RandomNetwork(rng, 120, 25));
  TripletIndexOptions o;
  o.max_side_m = 12;
  TripletIndex index;
  index.SetRegion(net, {0, 0}, 40, o);
  EXPECT_EQ(index.num_landmarks(), 120);
  // Brute force: every CCW-oriented triplet with valid sides and angles, in
  // its three rotations.
  std::vector<std::tuple<int, int, int, double, double, double>> all;
  const double cmin = std::cos(o.min_angle_deg * M_PI / 180);
  auto angle_ok = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    return (b - a).dot(c - a) <= cmin * (b - a).norm() * (c - a).norm();
  };
  for (int i = 0; i < 120; ++i)
    for (int j = i + 1; j < 120; ++j)
      for (int k = j + 1; k < 120; ++k) {
        const auto &a = net.point(i), &b = net.point(j), &c = net.point(k);
        const double s[3] = {(a - b).norm(), (b - c).norm(), (c - a).norm()};
        if (*std::min_element(s, s + 3) < o.min_side_m || *std::max_element(s, s + 3) > o.max_side_m) continue;
        if (!angle_ok(a, b, c) || !angle_ok(b, c, a) || !angle_ok(c, a, b)) continue;
        int v[3] = {i, j, k};
        if ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x() < 0) std::swap(v[1], v[2]);
        for (int r = 0; r < 3; ++r) {
          const int p0 = v[r], p1 = v[(r + 1) % 3], p2 = v[(r + 2) % 3];
          all.emplace_back(p0, p1, p2, (net.point(p0) - net.point(p1)).norm(), (net.point(p1) - net.point(p2)).norm(),
                           (net.point(p2) - net.point(p0)).norm());
        }
      }
  size_t answers = 0;
  for (int q = 0; q < 100; ++q) {
    const auto& ref = all[rng.UniformInt(all.size())];
    const double a = std::get<3>(ref) + rng.Uniform(-0.3, 0.3), b = std::get<4>(ref) + rng.Uniform(-0.3, 0.3),
                 c = std::get<5>(ref) + rng.Uniform(-0.3, 0.3);
    const double t = 0.4;
    // Half the queries with windows covering everything, half with windows
    // of 3-15 m around the reference triangle's vertices, shifted.
    Eigen::Vector2d window[3];
    double window_r[3];
    const int ref_v[3] = {std::get<0>(ref), std::get<1>(ref), std::get<2>(ref)};
    for (int e = 0; e < 3; ++e) {
      window[e] = q % 2 ? Eigen::Vector2d(0, 0) : net.point(ref_v[e]) + Eigen::Vector2d(rng.Uniform(-2, 2), rng.Uniform(-2, 2));
      window_r[e] = q % 2 ? 100 : rng.Uniform(3, 15);
    }
    // A third of the queries limit the directions of the sides from v0
    // (half-angles of 10-120 deg, one side only in one query of six).
    SideCone cone;
    if (q % 3 == 0) {
      const double d01 = rng.Uniform(-M_PI, M_PI), d02 = d01 + rng.Uniform(0.3, 1.5);
      cone.u01 = {std::cos(d01), std::sin(d01)}, cone.u02 = {std::cos(d02), std::sin(d02)};
      cone.cos01 = std::cos(rng.Uniform(10, 120) * M_PI / 180);
      cone.cos02 = q % 6 == 0 ? -1 : std::cos(rng.Uniform(10, 120) * M_PI / 180);
    }
    auto in_cone = [&](const Eigen::Vector2d& v, const Eigen::Vector2d& u, double cosl) {
      return cosl <= -1 || std::acos(std::clamp(v.normalized().dot(u), -1.0, 1.0)) <= std::acos(cosl);
    };
    std::set<std::tuple<int, int, int>> got, want;
    index.Query(a, b, c, t, t, t, window, window_r, cone, [&](int v0, int v1, int v2) {
      EXPECT_TRUE(got.insert({v0, v1, v2}).second) << "visited twice";
    });
    for (const auto& x : all) {
      const int xv[3] = {std::get<0>(x), std::get<1>(x), std::get<2>(x)};
      bool inside = in_cone(net.point(xv[1]) - net.point(xv[0]), cone.u01, cone.cos01) &&
                    in_cone(net.point(xv[2]) - net.point(xv[0]), cone.u02, cone.cos02);
      for (int e = 0; e < 3; ++e) inside = inside && (net.point(xv[e]) - window[e]).norm() <= window_r[e];
      if (inside && std::abs(std::get<3>(x) - a) <= t && std::abs(std::get<4>(x) - b) <= t &&
          std::abs(std::get<5>(x) - c) <= t)
        want.insert({xv[0], xv[1], xv[2]});
    }
    EXPECT_EQ(got, want);
    // Admits() says which of them the query visits (CM's carried
    // hypotheses), and never the clockwise order.
    std::set<std::tuple<int, int, int>> admitted;
    for (const auto& x : all) {
      const int p0 = std::get<0>(x), p1 = std::get<1>(x), p2 = std::get<2>(x);
      if (index.Admits(a, b, c, t, t, t, window, window_r, cone, p0, p1, p2)) admitted.insert({p0, p1, p2});
      EXPECT_FALSE(index.Admits(a, b, c, t, t, t, window, window_r, cone, p0, p2, p1));
    }
    EXPECT_EQ(admitted, got);
    answers += got.size();
  }
  EXPECT_GT(answers, 100u);  // the queries were not all empty
}

// SideCone::OfRotationGate holds every triangle CM's heading gate admits:
// random local triangles, triangles whose sides are within the tolerances
// (drawn over the whole box, its corners included), turned and moved at
// random; each whose least-squares rotation passes the gate has both sides
// from v0 inside the cone. And the cone is narrow enough to be worth it.
TEST(SideCone, HoldsEveryTriangleTheRotationGateAdmits) {
  Rng rng(31);
  const double min_angle = 12;
  const double cos_min = std::cos(min_angle * M_PI / 180);
  auto well_shaped = [&](const Eigen::Vector2d* p) {
    for (int e = 0; e < 3; ++e) {
      const Eigen::Vector2d u = p[(e + 1) % 3] - p[e], w = p[(e + 2) % 3] - p[e];
      if (u.dot(w) > cos_min * u.norm() * w.norm()) return false;
    }
    return true;
  };
  size_t admitted = 0, narrow = 0, limited = 0;  // narrow: of the tolerance 0.3 m cones, those that limit
  double widening_sum = 0;
  for (int t = 0; t < 3000; ++t) {
    Eigen::Vector2d v[3];
    double s[3];
    do {
      for (auto& p : v) p = {rng.Uniform(-6, 6), rng.Uniform(-6, 6)};
      if ((v[1] - v[0]).x() * (v[2] - v[0]).y() - (v[1] - v[0]).y() * (v[2] - v[0]).x() < 0) std::swap(v[1], v[2]);
      for (int e = 0; e < 3; ++e) s[e] = (v[e] - v[(e + 1) % 3]).norm();
    } while (*std::min_element(s, s + 3) < 2 || !well_shaped(v));
    const double tol = t % 3 == 0 ? 0.3 : rng.Uniform(0.05, 1.2);
    const double gate = rng.Uniform(3, 60) * M_PI / 180;
    const SideCone cone = SideCone::OfRotationGate(v, s[0], s[1], s[2], tol, tol, tol, min_angle, gate);
    limited += cone.cos01 > -1;
    if (t % 3 == 0 && cone.cos01 > -1) {
      ++narrow;
      widening_sum += std::acos(cone.cos01) - gate;
    }
    for (int k = 0; k < 40; ++k) {
      // The other triangle from its sides (corners of the box one time in
      // four), v0 at the origin, v1 on the x axis, then turned and moved.
      double sb[3];
      for (int e = 0; e < 3; ++e) sb[e] = s[e] + (k % 4 == 0 ? (rng.Uniform() < 0.5 ? -tol : tol) : rng.Uniform(-tol, tol));
      const double x = (sb[0] * sb[0] + sb[2] * sb[2] - sb[1] * sb[1]) / (2 * sb[0]), y2 = sb[2] * sb[2] - x * x;
      if (y2 <= 0) continue;
      const double rot = rng.Uniform(-1.3, 1.3) * gate + std::atan2((v[1] - v[0]).y(), (v[1] - v[0]).x());
      const Eigen::Vector2d move(rng.Uniform(-20, 20), rng.Uniform(-20, 20));
      const Eigen::Vector2d b0(0, 0), b1(sb[0], 0), b2(x, std::sqrt(y2));
      Eigen::Vector2d w[3];
      for (int e = 0; e < 3; ++e) {
        const Eigen::Vector2d& p = e == 0 ? b0 : e == 1 ? b1 : b2;
        w[e] = Eigen::Vector2d(std::cos(rot) * p.x() - std::sin(rot) * p.y(), std::sin(rot) * p.x() + std::cos(rot) * p.y()) + move;
      }
      if (!well_shaped(w)) continue;
      // The least-squares rotation of v onto w, as CM computes it.
      const Eigen::Vector2d vc = (v[0] + v[1] + v[2]) / 3, wc = (w[0] + w[1] + w[2]) / 3;
      double sdot = 0, scross = 0;
      for (int e = 0; e < 3; ++e) {
        const Eigen::Vector2d p = v[e] - vc, q = w[e] - wc;
        sdot += p.dot(q);
        scross += p.x() * q.y() - p.y() * q.x();
      }
      if (std::abs(std::atan2(scross, sdot)) > gate) continue;
      ++admitted;
      const Eigen::Vector2d u = w[1] - w[0], r = w[2] - w[0];
      ASSERT_TRUE(SideCone::Within(u, u.squaredNorm(), cone.u01, cone.cos01)) << "triangle " << t << ", sample " << k;
      ASSERT_TRUE(SideCone::Within(r, r.squaredNorm(), cone.u02, cone.cos02)) << "triangle " << t << ", sample " << k;
    }
  }
  EXPECT_GT(admitted, 60000u);
  EXPECT_GT(limited, 2800u);  // of 3000: gates up to 60 deg, tolerances up to 1.2 m
  EXPECT_EQ(narrow, 1000u);   // every cone at 0.3 m
  EXPECT_LT(widening_sum / narrow * 180 / M_PI, 10.0);  // 7.9 deg wider than the gate on average
}

// The cached queries visit exactly what a fresh query visits, in its order,
// along what CM asks at the attempts of a run: the same triangles again with
// windows a little wider and shifted, tolerances up or down, the index
// set to a moved region in between, and keys reused for other triangles.
TEST(TripletIndex, CachedQueriesVisitWhatQueryVisits) {
  Rng rng(12);
  const OrbitalNetwork net(RandomNetwork(rng, 400, 30));
  TripletIndexOptions o;
  TripletIndex index;
  index.SetRegion(net, {-6, 0}, 24, o);
  struct Triangle {
    double s[3], t[3];
    Eigen::Vector2d window[3];
    double window_r[3];
    SideCone cone;
  };
  // Each around three landmarks 2-10 m apart (shifted windows of 3-8 m),
  // every other one with its sides from v0 within 20-90 deg of theirs.
  std::vector<Triangle> tris;
  while (tris.size() < 40) {
    const int v[3] = {static_cast<int>(rng.UniformInt(400)), static_cast<int>(rng.UniformInt(400)),
                      static_cast<int>(rng.UniformInt(400))};
    Triangle tri;
    bool ok = true;
    for (int e = 0; e < 3; ++e) {
      tri.s[e] = (net.point(v[e]) - net.point(v[(e + 1) % 3])).norm();
      ok = ok && tri.s[e] >= 2 && tri.s[e] <= 10;
      tri.t[e] = rng.Uniform(0.3, 1.0);
      tri.window[e] = net.point(v[e]) + Eigen::Vector2d(rng.Uniform(-2, 2), rng.Uniform(-2, 2));
      tri.window_r[e] = rng.Uniform(3, 8);
    }
    if (tris.size() % 2) {
      tri.cone.u01 = (net.point(v[1]) - net.point(v[0])).normalized();
      tri.cone.u02 = (net.point(v[2]) - net.point(v[0])).normalized();
      tri.cone.cos01 = std::cos(rng.Uniform(20, 90) * M_PI / 180);
      tri.cone.cos02 = std::cos(rng.Uniform(20, 90) * M_PI / 180);
    }
    if (ok) tris.push_back(tri);
  }
  size_t visits = 0;
  for (int attempt = 0; attempt < 8; ++attempt) {
    // The region moves (windows that were inside the old one reach past
    // it), then shrinks (cached vertices fall outside it).
    if (attempt == 4) {
      index.SetRegion(net, {6, 0}, 24, o);
    }
    if (attempt == 6) {
      index.SetRegion(net, {6, 0}, 12, o);
    }
    const bool moved = attempt == 4 || attempt == 6;
    for (size_t i = 0; i < tris.size(); ++i) {
      Triangle& tri = tris[i];
      // (unchanged right after a region change: answered from the old region's entries)
      for (int e = 0; e < 3 && !moved; ++e) {
        tri.window_r[e] *= rng.Uniform(1.0, 1.06);
        tri.window[e] += Eigen::Vector2d(rng.Uniform(-0.05, 0.05), rng.Uniform(-0.05, 0.05));
        tri.t[e] *= rng.Uniform(0.97, 1.03);
        tri.s[e] += rng.Uniform(-0.02, 0.02);
      }
      std::vector<std::array<int, 3>> want, got;
      index.Query(tri.s[0], tri.s[1], tri.s[2], tri.t[0], tri.t[1], tri.t[2], tri.window, tri.window_r, tri.cone,
                  [&](int a, int b, int c) { want.push_back({a, b, c}); });
      // Keys 0-29 name one triangle each; 30-39 share key 30.
      index.QueryCached(std::min<uint64_t>(i, 30), tri.s[0], tri.s[1], tri.s[2], tri.t[0], tri.t[1], tri.t[2],
                        tri.window, tri.window_r, tri.cone, [&](int a, int b, int c) { got.push_back({a, b, c}); });
      ASSERT_EQ(got, want) << "triangle " << i << ", attempt " << attempt;
      visits += got.size();
    }
  }
  EXPECT_GT(visits, 200u);                    // the queries were not empty
  EXPECT_GT(index.cache_stats().hits, 30);     // answered from the cache
  EXPECT_GT(index.cache_stats().misses, 40);   // and enumerated again when it did not contain them
}

// A field far denser than the matching budgets for (12 landmarks per m^2):
// one wide query holds millions of triplets. It is answered as Query answers
// it, and the cache keeps none of it.
TEST(TripletIndex, AQueryTooWideToCacheIsAnsweredUncached) {
  Rng rng(5);
  const OrbitalNetwork net(RandomNetwork(rng, 3000, 8));
  TripletIndex index;
  index.SetRegion(net, {0, 0}, 30, TripletIndexOptions());
  const Eigen::Vector2d window[3] = {{0, 0}, {0, 0}, {0, 0}};
  const double window_r[3] = {100, 100, 100};
  size_t want = 0, got = 0;
  uint64_t want_hash = 0, got_hash = 0;
  auto mix = [](uint64_t h, int a, int b, int c) { return (h * 1000003u) ^ (uint64_t(a) << 40 ^ uint64_t(b) << 20 ^ c); };
  index.Query(5, 5, 5, 0.25, 0.25, 0.25, window, window_r, SideCone(), [&](int a, int b, int c) {
    ++want;
    want_hash = mix(want_hash, a, b, c);
  });
  index.QueryCached(1, 5, 5, 5, 0.25, 0.25, 0.25, window, window_r, SideCone(), [&](int a, int b, int c) {
    ++got;
    got_hash = mix(got_hash, a, b, c);
  });
  EXPECT_GT(want, 500000u);  // the per-query cap of the cache
  EXPECT_EQ(got, want);
  EXPECT_EQ(got_hash, want_hash);
  EXPECT_EQ(index.cached_triplets(), 0u);
}

// One rock per 4 m^2 over 80 m x 80 m: the table of every triangle within
// 16 m would hold ~1600 x C(200, 2) entries; the neighbour lists hold each
// landmark's ~200 neighbours, so the default cap is far away. A list is
// built when a query first takes its landmark as a first vertex.
TEST(TripletIndex, DenseNetworkFitsTheDefaultCap) {
  Rng rng(3);
  const OrbitalNetwork net(RandomNetwork(rng, 1600, 40));
  TripletIndex index;
  index.SetRegion(net, {0, 0}, 60, TripletIndexOptions());
  EXPECT_EQ(index.num_landmarks(), 1600);
  EXPECT_EQ(index.size(), 0u);
  const Eigen::Vector2d window[3] = {{0, 0}, {0, 0}, {0, 0}};
  const double window_r[3] = {100, 100, 100};
  size_t visits = 0;
  index.Query(5, 5, 5, 0.3, 0.3, 0.3, window, window_r, SideCone(), [&](int, int, int) { ++visits; });
  EXPECT_GT(visits, 0u);
  EXPECT_LT(index.size(), 1600u * 210u);  // within 16 m of an inner landmark: ~200 at 0.25 per m^2
  EXPECT_GT(index.size(), 1600u * 80u);   // border landmarks have fewer
}

// Beyond the cap the lists are dropped and built again: the same visits,
// at most the cap plus one list held.
TEST(TripletIndex, CappedListsGiveTheSameVisits) {
  Rng rng(2);
  const OrbitalNetwork net(RandomNetwork(rng, 300, 10));
  TripletIndexOptions small;
  small.max_entries = 1000;
  TripletIndex capped, uncapped;
  capped.SetRegion(net, {0, 0}, 20, small);
  uncapped.SetRegion(net, {0, 0}, 20, TripletIndexOptions());
  size_t visits = 0, longest = 0;
  for (int q = 0; q < 30; ++q) {
    const Eigen::Vector2d window[3] = {{rng.Uniform(-8, 8), rng.Uniform(-8, 8)}, {0, 0}, {0, 0}};
    const double window_r[3] = {rng.Uniform(2, 6), 30, 30};
    const double a = rng.Uniform(2, 8), b = rng.Uniform(2, 8), c = rng.Uniform(2, 8);
    std::vector<std::array<int, 3>> got, want;
    capped.Query(a, b, c, 0.3, 0.3, 0.3, window, window_r, SideCone(),
                 [&](int x, int y, int z) { got.push_back({x, y, z}); });
    uncapped.Query(a, b, c, 0.3, 0.3, 0.3, window, window_r, SideCone(),
                   [&](int x, int y, int z) { want.push_back({x, y, z}); });
    ASSERT_EQ(got, want) << "query " << q;
    visits += got.size();
    EXPECT_LE(capped.size(), 1000u + 300u);
    longest = std::max(longest, uncapped.size());
  }
  EXPECT_GT(visits, 100u);
  EXPECT_GT(longest, 3000u);  // the lists the capped index dropped
}

}  // namespace
}  // namespace alper::cm
