#include "localizers/cm/constellation_matching.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/rng.h"

namespace alper::cm {
namespace {

// An orbital network of random rocks; the local network sees a patch of it
// in the odometry frame O (world_from_odom = truth), with measurement noise
// and some landmarks without orbital counterpart.
struct Scenario {
  OrbitalNetwork orbital;
  LocalConstellation local;
  Pose2 world_from_odom;
  Pose2 world_from_rover;
};

Scenario MakeScenario(Rng& rng, int n_local, int n_outliers, double density_per_m2, double noise_m,
                      const Pose2& world_from_odom) {
  Scenario s;
  std::vector<loc::OrbitalLandmark> orb;
  const double half = 50;
  const int n = static_cast<int>(density_per_m2 * 4 * half * half);
  for (int i = 0; i < n; ++i) orb.push_back({i, {rng.Uniform(-half, half), rng.Uniform(-half, half)}, 0.25});
  s.orbital = OrbitalNetwork(orb);
  s.world_from_odom = world_from_odom;
  const Pose2 odom_from_world = world_from_odom.Inverse();
  // Rover at the world origin looking east; local landmarks: the orbital
  // ones within 12 m ahead.
  s.world_from_rover = Pose2(0, 0, 0.0);
  s.local.odom_from_rover = odom_from_world * s.world_from_rover;
  std::vector<int> near;
  s.orbital.Near({6, 0}, 8, &near);
  int used = 0;
  for (int k : near) {
    if (used == n_local) break;
    LocalLandmark l;
    l.point_in_odom = odom_from_world * s.orbital.point(k) + noise_m * Eigen::Vector2d(rng.Normal(), rng.Normal());
    l.measurement_var = noise_m * noise_m + 0.01;
    l.observations = 5;
    l.diameter_m = 0.5;
    l.height_m = 0.25;
    l.lever_m = 5;
    s.local.points.push_back(l.point_in_odom);
    s.local.landmarks.push_back(l);
    ++used;
  }
  for (int k = 0; k < n_outliers; ++k) {
    LocalLandmark l;
    l.point_in_odom = odom_from_world * Eigen::Vector2d(rng.Uniform(0, 12), rng.Uniform(-6, 6));
    l.measurement_var = 0.01;
    l.observations = 5;
    l.diameter_m = 0.2;
    l.height_m = 0.09;
    s.local.points.push_back(l.point_in_odom);
    s.local.landmarks.push_back(l);
  }
  return s;
}

// 10 true landmarks (+3 outliers) against a 1/16 m^-2 orbital network, with
// the input pose 15 m and 12 deg off: the pose within 0.3 m and 1.5 deg
// (the noise, 0.1 m local + 0.25 m orbital, over ~10 matches spread on ~8 m:
// sigma ~0.1 m and ~0.6 deg), the covariance consistent with the error.
TEST(MatchConstellation, RecoversALargeOffset) {
  Rng rng(21);
  int ok = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Pose2 w_from_o(rng.Uniform(-15, 15), rng.Uniform(-15, 15), DegToRad(rng.Uniform(-12, 12)));
    Scenario s = MakeScenario(rng, 10, 3, 1.0 / 16, 0.1, w_from_o);
    const Eigen::Matrix3d cov = Eigen::Vector3d(100, 100, std::pow(DegToRad(10), 2)).asDiagonal();
    TripletIndex index;
    ConstellationMatchingReport rep;
    // Without the default's extra margin per hypothesis scored (a policy
    // set on campaigns, docs/cm.md): what is tested here is that the true
    // match is found and refined, not how conservative acceptance is.
    ConstellationMatchingOptions o;
    o.ambiguity_margin_per_log_hypothesis = 0;
    const bool success = MatchConstellation(s.local, s.orbital, &index, cov, o, &rep);
    if (!success) continue;
    ++ok;
    EXPECT_LT(std::hypot(rep.world_from_rover.x - s.world_from_rover.x, rep.world_from_rover.y - s.world_from_rover.y), 0.3);
    EXPECT_LT(std::abs(RadToDeg(WrapAngle(rep.world_from_rover.yaw - s.world_from_rover.yaw))), 1.5);
    EXPECT_GE(rep.inliers, 8);
    EXPECT_GT(rep.covariance(0, 0), 0);
    EXPECT_LT(std::sqrt(rep.covariance(0, 0)), 0.3);
  }
  EXPECT_GE(ok, 9);  // the network is well determined; one ambiguous roll is tolerated
}

// One rock per 4 m^2 (the paper17 dense scenes) and a 20 m / 10 deg input
// error: ~2800 orbital landmarks in the 3-sigma window. The triplet index
// must hold them (a table of every triangle overflowed here) and the answer
// must be the truth or no estimate, never a confident wrong pose.
TEST(MatchConstellation, DenseFieldWideWindow) {
  Rng rng(8);
  int estimated = 0;
  for (int trial = 0; trial < 4; ++trial) {
    const Pose2 w_from_o(rng.Uniform(-14, 14), rng.Uniform(-14, 14), DegToRad(rng.Uniform(-10, 10)));
    Scenario s = MakeScenario(rng, 30, 3, 0.25, 0.05, w_from_o);
    const Eigen::Matrix3d cov = Eigen::Vector3d(400, 400, std::pow(DegToRad(10), 2)).asDiagonal();
    TripletIndex index;
    ConstellationMatchingReport rep;
    const bool ok = MatchConstellation(s.local, s.orbital, &index, cov, ConstellationMatchingOptions(), &rep);
    EXPECT_EQ(rep.message.find("triplet index"), std::string::npos) << rep.message;
    EXPECT_GT(index.num_landmarks(), 2000);
    if (!ok) continue;
    ++estimated;
    EXPECT_LT(std::hypot(rep.world_from_rover.x - s.world_from_rover.x, rep.world_from_rover.y - s.world_from_rover.y),
              1.25);
  }
  EXPECT_GE(estimated, 2);  // 30 precise landmarks: the truth stands out
}

// The attempts of a run share one index, whose cache answers the triangles
// asked before: every attempt gives what the same index without its cache
// gives, to the bit, while the network grows and the window widens.
TEST(MatchConstellation, ACachedIndexAnswersAsAnUncachedOne) {
  Rng rng(31);
  Scenario s = MakeScenario(rng, 12, 3, 1.0 / 16, 0.1, Pose2(6, -4, DegToRad(5)));
  for (size_t m = 0; m < s.local.landmarks.size(); ++m) s.local.landmarks[m].id = static_cast<int>(m);
  TripletIndex shared, uncached;
  uncached.set_caching(false);
  int cached = 0;
  for (int attempt = 0; attempt < 6; ++attempt) {
    LocalConstellation local = s.local;
    const size_t n = 10 + attempt;  // one more landmark per attempt
    local.points.resize(std::min(n, local.points.size()));
    local.landmarks.resize(local.points.size());
    const double sigma = 4.0 + 0.2 * attempt;  // m, the input pose uncertainty grows
    const Eigen::Matrix3d cov = Eigen::Vector3d(sigma * sigma, sigma * sigma, std::pow(DegToRad(6), 2)).asDiagonal();
    ConstellationMatchingReport with_cache, fresh_rep;
    const bool a = MatchConstellation(local, s.orbital, &shared, cov, ConstellationMatchingOptions(), &with_cache);
    const bool b = MatchConstellation(local, s.orbital, &uncached, cov, ConstellationMatchingOptions(), &fresh_rep);
    ASSERT_EQ(a, b) << "attempt " << attempt;
    EXPECT_EQ(with_cache.message, fresh_rep.message);
    EXPECT_EQ(with_cache.hypotheses, fresh_rep.hypotheses);
    EXPECT_EQ(with_cache.pruned, fresh_rep.pruned);
    EXPECT_EQ(with_cache.best_score, fresh_rep.best_score);
    EXPECT_EQ(with_cache.best_world_from_rover.x, fresh_rep.best_world_from_rover.x);
    EXPECT_EQ(with_cache.best_world_from_rover.yaw, fresh_rep.best_world_from_rover.yaw);
    EXPECT_EQ(fresh_rep.cached_queries, 0);
    cached += with_cache.cached_queries;
  }
  EXPECT_GT(cached, 50);  // later attempts were answered from the cache
}

TEST(MatchConstellation, ReportsWhyThereIsNoEstimate) {
  Rng rng(5);
  Scenario s = MakeScenario(rng, 8, 0, 1.0 / 16, 0.05, Pose2(1, 1, 0.1));
  const Eigen::Matrix3d cov = Eigen::Vector3d(4, 4, 0.01).asDiagonal();
  ConstellationMatchingOptions o;
  TripletIndex index;
  ConstellationMatchingReport rep;

  EXPECT_FALSE(MatchConstellation(s.local, OrbitalNetwork(), &index, cov, o, &rep));
  EXPECT_EQ(rep.message, "empty orbital network");

  LocalConstellation few = s.local;
  few.points.resize(2);
  few.landmarks.resize(2);
  EXPECT_FALSE(MatchConstellation(few, s.orbital, &index, cov, o, &rep));
  EXPECT_EQ(rep.message, "too few landmarks: 2 < 6");
  // Five perfect landmarks cannot give the triangle and 3 more matches; with
  // 2 more asked they estimate.
  few = s.local;
  few.points.resize(5);
  few.landmarks.resize(5);
  EXPECT_FALSE(MatchConstellation(few, s.orbital, &index, cov, o, &rep));
  EXPECT_EQ(rep.message, "too few landmarks: 5 < 6");
  ConstellationMatchingOptions two = o;
  two.min_extra_inliers = 2;
  two.min_score = 0;
  two.min_score_per_log_hypothesis = 0;
  EXPECT_TRUE(MatchConstellation(few, s.orbital, &index, cov, two, &rep)) << rep.message;

  // Collinear and coincident landmarks: no triangle to match.
  LocalConstellation line = s.local;
  for (size_t i = 0; i < line.size(); ++i) line.points[i] = line.landmarks[i].point_in_odom = {2.0 + i, 0.0};
  EXPECT_FALSE(MatchConstellation(line, s.orbital, &index, cov, o, &rep));
  EXPECT_NE(rep.message.find("no well-shaped local triangle"), std::string::npos) << rep.message;
  LocalConstellation same = s.local;
  for (size_t i = 0; i < same.size(); ++i) same.points[i] = same.landmarks[i].point_in_odom = {3.0, 1.0};
  EXPECT_FALSE(MatchConstellation(same, s.orbital, &index, cov, o, &rep));
  EXPECT_NE(rep.message.find("no well-shaped local triangle"), std::string::npos);

  // Far from every orbital landmark.
  LocalConstellation away = s.local;
  for (auto& p : away.points) p += Eigen::Vector2d(500, 0);
  away.odom_from_rover.x += 500;
  EXPECT_FALSE(MatchConstellation(away, s.orbital, &index, cov, o, &rep));
  EXPECT_EQ(rep.message, "no orbital landmark in the search window");

  Eigen::Matrix3d bad = cov;
  bad(0, 0) = NAN;
  EXPECT_THROW(MatchConstellation(s.local, s.orbital, &index, bad, o, &rep), Error);
}

// A perfect lattice is self-similar: every shift by the lattice step is as
// good as the truth. With a window wide enough to hold several of them the
// answer must be "ambiguous" (or no estimate), never a confident wrong pose.
TEST(MatchConstellation, SelfSimilarNetworkIsAmbiguous) {
  std::vector<loc::OrbitalLandmark> orb;
  int id = 0;
  for (int i = -20; i <= 20; ++i)
    for (int j = -20; j <= 20; ++j) orb.push_back({id++, {3.0 * i, 4.0 * j}, 0.25});
  const OrbitalNetwork net(orb);
  LocalConstellation local;
  local.odom_from_rover = Pose2(0, 0, 0);
  for (const auto& p : std::vector<Eigen::Vector2d>{{3, 0}, {6, 4}, {9, -4}, {3, 8}, {6, -8}, {12, 0}, {9, 4}}) {
    LocalLandmark l;
    l.point_in_odom = p;
    l.measurement_var = 0.01;
    l.observations = 5;
    l.diameter_m = 0.5;
    l.height_m = 0.25;
    local.points.push_back(p);
    local.landmarks.push_back(l);
  }
  const Eigen::Matrix3d cov = Eigen::Vector3d(100, 100, 0.01).asDiagonal();
  TripletIndex index;
  ConstellationMatchingReport rep;
  const bool ok = MatchConstellation(local, net, &index, cov, ConstellationMatchingOptions(), &rep);
  if (ok) {
    // Only acceptable if it is the truth (identity).
    EXPECT_LT(std::hypot(rep.world_from_rover.x, rep.world_from_rover.y), 1.25);
  } else {
    const bool why = rep.message.find("ambiguous") != std::string::npos ||
                     rep.message.find("no consistent match") != std::string::npos;
    EXPECT_TRUE(why) << rep.message;
  }
}

}  // namespace
}  // namespace alper::cm
