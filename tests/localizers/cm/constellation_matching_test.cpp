#include "alper/localizers/cm/constellation_matching.h"

#include <cmath>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/rng.h"
#include "alper/localizers/cm/local_network.h"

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

// A rover drives 16 m east through a 1 / 9 m^2 rock field with odometry
// 5 % long and turning 0.15 deg/m (the input states both as its drift
// model), seeing the rocks 1.5-8 m ahead with 5 cm of noise: the local
// network is bent by up to 0.7 m over its length. Matching estimates the
// drift with the pose (its report's `drift`), scores the straightened
// network and finds the pose within 0.3 m and 1 deg, from a 6 m / 5 deg
// input error, for either sign of the drift.
TEST(MatchConstellation, EstimatesTheOdometryDriftOfABentNetwork) {
  const double scale = 0.05, rate = DegToRad(0.15);
  for (const double sign : {1.0, -1.0}) {
    Rng rng(sign > 0 ? 31 : 32);
    std::vector<loc::OrbitalLandmark> orb;
    for (int i = 0; i < 900; ++i) orb.push_back({i, {rng.Uniform(-30, 60), rng.Uniform(-15, 15)}, 0.1});
    OrbitalNetwork orbital(orb);
    LocalNetworkOptions no;
    no.correct_steps = false;  // which would straighten the network (LocalNetwork's tests)
    LocalNetwork net(no);
    Pose2 truth(0, 0, 0), odo(5, -3, DegToRad(5));
    const Pose2 step(0.3, 0, 0);
    for (int k = 0; k <= 53; ++k) {
      if (k > 0) {
        truth = truth * step;
        odo = odo * Pose2((1 + sign * scale) * step.x, 0, sign * rate * step.x);
      }
      const double dist = 0.3 * k;
      const double sys = scale * dist + 0.5 * rate * dist * dist;
      loc::LocalizerInput in;
      in.world_from_rover = odo;
      in.covariance = Eigen::Vector3d(36 + sys * sys, 36 + sys * sys, std::pow(DegToRad(5), 2) + std::pow(rate * dist, 2))
                          .asDiagonal();
      in.distance_m = dist;
      in.odometry.known = true;
      in.odometry.scale_sigma = scale;
      in.odometry.heading_rate_sigma = rate;
      std::vector<RockCandidate> seen;
      for (const auto& l : orb) {
        const Eigen::Vector2d p = truth.Inverse() * l.point_in_world;
        if (p.x() < 1.5 || p.x() > 8 || std::abs(p.y()) > 4) continue;
        RockCandidate c;
        c.point_in_level = p + 0.05 * Eigen::Vector2d(rng.Normal(), rng.Normal());
        c.sigma_m = 0.05;
        c.diameter_m = 0.5;
        c.height_m = 0.25;
        c.range_m = p.norm();
        seen.push_back(c);
      }
      net.Update(in, seen);
    }
    const LocalConstellation local = net.Constellation();
    ASSERT_EQ(local.drift_jacobian.size(), local.size());
    TripletIndex index;
    ConstellationMatchingReport rep;
    const Eigen::Matrix3d cov = Eigen::Vector3d(36, 36, std::pow(DegToRad(5), 2)).asDiagonal();
    ASSERT_TRUE(MatchConstellation(local, orbital, &index, cov, ConstellationMatchingOptions(), &rep)) << rep.message;
    EXPECT_LT(std::hypot(rep.world_from_rover.x - truth.x, rep.world_from_rover.y - truth.y), 0.3) << sign;
    EXPECT_LT(std::abs(RadToDeg(WrapAngle(rep.world_from_rover.yaw - truth.yaw))), 1.0) << sign;
    EXPECT_NEAR(rep.drift.x(), sign * scale, 0.03) << sign;
    EXPECT_NEAR(RadToDeg(rep.drift.y()), sign * 0.15, 0.1) << sign;
  }
}

// A local network whose rocks are not in the orbital network (another
// field of the same density, 1 / 9 m^2, under it): every pose a search
// finds is a chance alignment, and a 20 m / 20 deg window holds tens of
// thousands. With thresholds loose enough to accept some of them (no
// minimum score, a 2-nat ambiguity margin), the chance test (the best of the
// network's mirror images, which have no rigid counterpart) still refuses
// every one, while the same network over its own rocks is accepted.
TEST(MatchConstellation, RefusesANetworkThatIsNotInTheOrbitalOne) {
  Rng rng(41);
  int accepted = 0, accepted_without = 0, true_accepted = 0;
  const int trials = 40;
  for (int trial = 0; trial < trials; ++trial) {
    Scenario s = MakeScenario(rng, 12, 0, 1.0 / 9, 0.05, Pose2(rng.Uniform(-10, 10), rng.Uniform(-10, 10), 0.2));
    std::vector<loc::OrbitalLandmark> other;
    for (int i = 0; i < 1111; ++i) other.push_back({i, {rng.Uniform(-50, 50), rng.Uniform(-50, 50)}, 0.25});
    const OrbitalNetwork displaced(other);
    const Eigen::Matrix3d cov = Eigen::Vector3d(400 / 9.0, 400 / 9.0, std::pow(DegToRad(20) / 3, 2)).asDiagonal();
    ConstellationMatchingOptions o;
    o.min_score = 0;
    o.ambiguity_margin = 2;
    o.ambiguity_margin_per_log_hypothesis = o.min_score_per_log_hypothesis = 0;
    o.null_searches = 4;
    ConstellationMatchingReport rep;
    TripletIndex i1, i2, i3;
    accepted += MatchConstellation(s.local, displaced, &i1, cov, o, &rep);
    true_accepted += MatchConstellation(s.local, s.orbital, &i2, cov, o, &rep);
    EXPECT_TRUE(std::isfinite(rep.null_best_score) || !rep.success);
    o.null_searches = 0;
    accepted_without += MatchConstellation(s.local, displaced, &i3, cov, o, &rep);
  }
  EXPECT_EQ(accepted, 0);
  EXPECT_GE(accepted_without, trials / 10) << "the loose thresholds alone";
  EXPECT_GE(true_accepted, trials * 9 / 10);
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

// In a field four times as dense as 1 / 16 m^2 (budget_density_m2), a
// search scores a quarter of max_hypotheses, and its thresholds count what
// the whole budget would have: the hypotheses of the triangles tried,
// extrapolated to every triangle, up to max_hypotheses. At 20 m / 10 deg the
// whole budget itself covers two local triangles of the ~3800 here, and
// the cut one a part of the first: it may miss the truth that the whole
// one finds (one trial of four), never gives a wrong pose. Below 1 / 16 m^2
// the budget is the whole one.
TEST(MatchConstellation, ADenseFieldScoresACutBudget) {
  Rng rng(8);
  int estimated = 0, estimated_whole = 0;
  for (int trial = 0; trial < 4; ++trial) {
    const Pose2 w_from_o(rng.Uniform(-14, 14), rng.Uniform(-14, 14), DegToRad(rng.Uniform(-10, 10)));
    Scenario s = MakeScenario(rng, 30, 3, 0.25, 0.05, w_from_o);
    const Eigen::Matrix3d cov = Eigen::Vector3d(400, 400, std::pow(DegToRad(10), 2)).asDiagonal();
    ConstellationMatchingOptions o, whole;
    whole.budget_density_m2 = 0;
    TripletIndex index, index_whole;
    ConstellationMatchingReport rep, rep_whole;
    const bool ok = MatchConstellation(s.local, s.orbital, &index, cov, o, &rep);
    const bool ok_whole = MatchConstellation(s.local, s.orbital, &index_whole, cov, whole, &rep_whole);
    EXPECT_NEAR(rep.density_per_m2, 0.25, 0.03);
    EXPECT_EQ(rep.budget, static_cast<int>(o.max_hypotheses * o.budget_density_m2 / rep.density_per_m2));
    EXPECT_EQ(rep_whole.budget, o.max_hypotheses);
    EXPECT_LE(rep.hypotheses, rep.budget);
    EXPECT_GT(rep_whole.hypotheses, rep.budget);  // the whole budget scores more here
    if (rep.hypotheses == rep.budget) {
      EXPECT_GT(rep.counted_hypotheses, rep.hypotheses);
      EXPECT_LE(rep.counted_hypotheses, o.max_hypotheses);
    }
    for (const auto& [r, found] : {std::pair{&rep, ok}, std::pair{&rep_whole, ok_whole}}) {
      if (!found) continue;
      EXPECT_LT(std::hypot(r->world_from_rover.x - s.world_from_rover.x, r->world_from_rover.y - s.world_from_rover.y),
                1.25);
    }
    estimated += ok;
    estimated_whole += ok_whole;
  }
  EXPECT_GE(estimated, 2);
  EXPECT_GE(estimated, estimated_whole - 1);

  Scenario s = MakeScenario(rng, 10, 3, 1.0 / 32, 0.1, Pose2(3, -4, DegToRad(5)));
  TripletIndex index;
  ConstellationMatchingReport rep;
  MatchConstellation(s.local, s.orbital, &index, Eigen::Vector3d(100, 100, 0.03).asDiagonal(),
                     ConstellationMatchingOptions(), &rep);
  EXPECT_GT(rep.density_per_m2, 0.02);
  EXPECT_LT(rep.density_per_m2, 0.0625);
  EXPECT_EQ(rep.budget, ConstellationMatchingOptions().max_hypotheses);
}

// Two searches that must agree to the bit: their message, hypotheses
// counted and dropped, best score and best pose.
void ExpectTheSameSearch(const ConstellationMatchingReport& a, const ConstellationMatchingReport& b) {
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.hypotheses, b.hypotheses);
  EXPECT_EQ(a.pruned, b.pruned);
  EXPECT_EQ(a.best_score, b.best_score);
  EXPECT_EQ(a.best_world_from_rover.x, b.best_world_from_rover.x);
  EXPECT_EQ(a.best_world_from_rover.yaw, b.best_world_from_rover.yaw);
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
    ExpectTheSameSearch(with_cache, fresh_rep);
    EXPECT_EQ(fresh_rep.cached_queries, 0);
    cached += with_cache.cached_queries;
  }
  EXPECT_GT(cached, 50);  // later attempts were answered from the cache
}

// The bounded scoring (landmarks in the order in which a miss costs most,
// counterparts taken regardless, scored again when two landmarks found one)
// decides as the landmark-order scoring, to the bit: on networks where a
// rock gave two landmarks 0.2-0.3 m apart (as the extraction splits rocks),
// which find one counterpart, under narrow and wide windows.
TEST(MatchConstellation, BoundedScoringDecidesAsTheLandmarkOrder) {
  Rng rng(44);
  ConstellationMatchingOptions bounded, in_order;
  in_order.bounded_scoring = false;
  int estimated = 0, pruned = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const double sigma = trial % 2 ? 15 : 3;
    const Pose2 w_from_o(rng.Uniform(-sigma, sigma), rng.Uniform(-sigma, sigma), DegToRad(rng.Uniform(-5, 5)));
    Scenario s = MakeScenario(rng, 14, 3, 1.0 / 16, 0.1, w_from_o);
    for (int k = 0; k < 4; ++k) {  // split rocks
      LocalLandmark twin = s.local.landmarks[2 * k];
      const double a = rng.Uniform(0, 2 * M_PI), d = rng.Uniform(0.2, 0.3);
      twin.point_in_odom += d * Eigen::Vector2d(std::cos(a), std::sin(a));
      s.local.points.push_back(twin.point_in_odom);
      s.local.landmarks.push_back(twin);
    }
    const Eigen::Matrix3d cov = Eigen::Vector3d(sigma * sigma, sigma * sigma, std::pow(DegToRad(6), 2)).asDiagonal();
    TripletIndex i1, i2;
    ConstellationMatchingReport a, b;
    const bool ok_a = MatchConstellation(s.local, s.orbital, &i1, cov, bounded, &a);
    const bool ok_b = MatchConstellation(s.local, s.orbital, &i2, cov, in_order, &b);
    ASSERT_EQ(ok_a, ok_b) << "trial " << trial;
    ExpectTheSameSearch(a, b);
    EXPECT_EQ(a.second_score, b.second_score);
    EXPECT_EQ(a.best_extra, b.best_extra);
    estimated += ok_a;
    pruned += a.pruned;
  }
  EXPECT_GE(estimated, 4);
  EXPECT_GT(pruned, 1000);
}

// The first `n` landmarks of a scenario's local network.
LocalConstellation FirstLandmarks(const LocalConstellation& all, size_t n) {
  LocalConstellation l = all;
  l.points.resize(std::min(n, all.points.size()));
  l.landmarks.resize(l.points.size());
  return l;
}

// An attempt after another (a MatchMemory kept between them) searches only
// the local triangles with a landmark the first did not have, counts for its
// thresholds the hypotheses of the whole search, and finds the pose the
// whole search finds.
TEST(MatchConstellation, IncrementalAttemptSearchesTheNewTriangles) {
  Rng rng(31);
  Scenario s = MakeScenario(rng, 12, 0, 1.0 / 16, 0.1, Pose2(6, -4, DegToRad(5)));
  for (size_t m = 0; m < s.local.landmarks.size(); ++m) s.local.landmarks[m].id = static_cast<int>(m);
  const Eigen::Matrix3d cov = Eigen::Vector3d(16, 16, std::pow(DegToRad(6), 2)).asDiagonal();
  ConstellationMatchingOptions o;
  o.early_stop_score = 1e9;  // every triangle, so that the counts below are those of the shapes
  const LocalConstellation first = FirstLandmarks(s.local, 8);
  TripletIndex index;
  MatchMemory memory;
  ConstellationMatchingReport r1, r2, whole, old_only;
  MatchConstellation(first, s.orbital, &index, cov, o, &r1, &memory);
  EXPECT_EQ(r1.triangles_tried, r1.local_triangles);  // nothing searched before
  EXPECT_EQ(memory.searched_ids.size(), 8u);
  const bool ok = MatchConstellation(s.local, s.orbital, &index, cov, o, &r2, &memory);
  TripletIndex index2, index3;
  MatchConstellation(s.local, s.orbital, &index2, cov, o, &whole);  // no memory: the whole search
  MatchConstellation(first, s.orbital, &index3, cov, o, &old_only);
  ASSERT_GT(old_only.local_triangles, 10);
  EXPECT_EQ(r2.local_triangles, whole.local_triangles);
  EXPECT_EQ(whole.triangles_tried, whole.local_triangles);
  EXPECT_EQ(r2.triangles_tried, whole.local_triangles - old_only.local_triangles);
  EXPECT_GT(r2.carried, 0);
  EXPECT_LT(r2.hypotheses, whole.hypotheses);
  // The old triangles' hypotheses (the first attempt's) plus the new ones:
  // what the whole search scores.
  EXPECT_EQ(r2.counted_hypotheses, whole.hypotheses);
  ASSERT_TRUE(ok) << r2.message;
  ASSERT_TRUE(whole.success) << whole.message;
  EXPECT_NEAR(r2.world_from_rover.x, whole.world_from_rover.x, 0.01);
  EXPECT_NEAR(r2.world_from_rover.y, whole.world_from_rover.y, 0.01);
  EXPECT_LT(std::hypot(r2.world_from_rover.x - s.world_from_rover.x, r2.world_from_rover.y - s.world_from_rover.y),
            0.3);
  // Accepted after counting enough hypotheses, the decision is the whole
  // search's.
  {
    TripletIndex i4;
    MatchMemory m4;
    ConstellationMatchingOptions wide = o;
    wide.whole_search_min_hypotheses = 0;
    ConstellationMatchingReport a, b;
    MatchConstellation(first, s.orbital, &i4, cov, wide, &a, &m4);
    ASSERT_TRUE(MatchConstellation(s.local, s.orbital, &i4, cov, wide, &b, &m4)) << b.message;
    EXPECT_TRUE(b.whole_search);
    EXPECT_FALSE(r2.whole_search);
    EXPECT_EQ(b.hypotheses, whole.hypotheses);
    EXPECT_EQ(b.world_from_rover.x, whole.world_from_rover.x);
    EXPECT_EQ(b.world_from_rover.yaw, whole.world_from_rover.yaw);
  }
  // A forced attempt on the same landmarks (none new) searches them all again.
  ConstellationMatchingReport r3;
  MatchConstellation(s.local, s.orbital, &index, cov, o, &r3, &memory);
  EXPECT_EQ(r3.triangles_tried, whole.local_triangles);
}

// The true pose found at one attempt but refused (here: as ambiguous under
// an unreachable margin; a score threshold would prune it, as the scoring
// drops what could not pass) is scored again at the next, whose only new landmark has
// no orbital counterpart: no new triangle can find it, the carried
// hypothesis does.
TEST(MatchConstellation, TheBestHypothesesOfAnAttemptCompeteAtTheNext) {
  Rng rng(5);
  Scenario s = MakeScenario(rng, 9, 0, 1.0 / 16, 0.05, Pose2(1, 1, 0.1));
  for (size_t m = 0; m < s.local.landmarks.size(); ++m) s.local.landmarks[m].id = static_cast<int>(m);
  const Eigen::Matrix3d cov = Eigen::Vector3d(4, 4, 0.01).asDiagonal();
  ConstellationMatchingOptions strict;
  strict.ambiguity_margin = 1000;  // every distinct hypothesis a witness: refused at the end
  LocalConstellation more = s.local;
  // A rock the orbital network lacks, 3 m from every orbital landmark's
  // place in O, among the others.
  Eigen::Vector2d extra = Eigen::Vector2d::Zero();
  for (double best = 0, x = 2; x <= 12; x += 0.25)
    for (double y = -5; y <= 5; y += 0.25) {
      double d2 = 0;
      const Eigen::Vector2d w = s.world_from_odom * Eigen::Vector2d(x, y);
      if (s.orbital.Nearest(w, 3.0, &d2) < 0 && best == 0) best = 1, extra = Eigen::Vector2d(x, y);
    }
  ASSERT_NE(extra.norm(), 0.0) << "no empty place for the extra rock";
  LocalLandmark l = s.local.landmarks[0];
  l.id = 100;
  l.point_in_odom = extra;
  more.points.push_back(extra);
  more.landmarks.push_back(l);
  for (const bool carry : {true, false}) {
    SCOPED_TRACE(carry ? "carried" : "not carried");
    TripletIndex index;
    MatchMemory memory;
    ConstellationMatchingReport r1, r2;
    ASSERT_FALSE(MatchConstellation(s.local, s.orbital, &index, cov, strict, &r1, &memory));
    EXPECT_NE(r1.message.find("ambiguous"), std::string::npos) << r1.message;
    ASSERT_FALSE(memory.carried.empty());
    if (!carry) memory.carried.clear();
    const bool ok = MatchConstellation(more, s.orbital, &index, cov, ConstellationMatchingOptions(), &r2, &memory);
    if (carry) {
      ASSERT_TRUE(ok) << r2.message;
      EXPECT_GT(r2.carried, 0);
      EXPECT_LT(std::hypot(r2.world_from_rover.x - s.world_from_rover.x, r2.world_from_rover.y - s.world_from_rover.y),
                0.3);
    } else {
      EXPECT_FALSE(ok);
      EXPECT_EQ(r2.carried, 0);
    }
  }
}

// The bound the scoring prunes against holds for any yaw and any positive
// definite prior, correlated ones included, and is close where the yaw is
// small (the campaigns' priors are diagonal).
TEST(MatchConstellation, PriorTermLowerBoundHolds) {
  Rng rng(11);
  int tight = 0, small = 0;
  for (int i = 0; i < 20000; ++i) {
    Eigen::Matrix3d l = Eigen::Matrix3d::Zero();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c <= r; ++c) l(r, c) = r == c ? rng.Uniform(0.1, 2.0) : (i % 2 ? rng.Uniform(-1.0, 1.0) : 0.0);
    const Eigen::Matrix3d h = l * l.transpose();
    const Eigen::Vector2d dt(rng.Uniform(-30, 30), rng.Uniform(-30, 30));
    const double yaw = i % 3 == 0 ? rng.Uniform(-0.5, 0.5) : rng.Uniform(-M_PI, M_PI);
    const Eigen::Vector3d d(dt.x(), dt.y(), yaw);
    const double exact = 0.5 * d.dot(h * d);
    const double bound = PriorTermLowerBound(h, dt, std::cos(yaw), std::sin(yaw));
    ASSERT_LE(bound, exact) << "yaw " << yaw << " dt " << dt.transpose();
    if (i % 6 == 0) {  // diagonal, |yaw| < 0.5
      ++small;
      tight += exact - bound <= 1e-3 * (1 + exact);
    }
  }
  EXPECT_GT(tight, 0.99 * small);
  // The two signs of a yaw of pi (st = 0): either may be the angle.
  const Eigen::Matrix3d h = (Eigen::Matrix3d() << 1, 0, 0.5, 0, 1, 0, 0.5, 0, 1).finished();
  for (const double yaw : {M_PI, -M_PI}) {
    const Eigen::Vector3d d(3, 0, yaw);
    EXPECT_LE(PriorTermLowerBound(h, Eigen::Vector2d(3, 0), -1.0, 0.0), 0.5 * d.dot(h * d));
  }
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
