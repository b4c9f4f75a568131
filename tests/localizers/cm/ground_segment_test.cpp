#include "alper/localizers/cm/ground_segment.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/testing/cm/synthetic_scene.h"

namespace alper::cm {
namespace {

std::vector<Rock> Grid(int n, double spacing, double diameter) {
  std::vector<Rock> r;
  long long id = 1;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) r.push_back({id++, (i - n / 2) * spacing, (j - n / 2) * spacing, 0, diameter, 0.3});
  return r;
}

// 1600 visible rocks: the measured miss share, click spread and spurious
// count match the options within 4 binomial / chi sigmas.
TEST(SimulatedOperator, PicksFollowTheOptions) {
  const Georef g{-50, 50, 0.25, 400, 400};
  auto rocks = Grid(40, 2.4, 0.5);
  rocks.push_back({9999, 0.3, 0.3, 0, 0.1, 0.05});  // too small to be seen
  SimulatedOperatorOptions o;
  o.click_sigma_px = 1.2;
  o.miss_rate = 0.2;
  o.spurious_rate = 0.1;
  Rng rng(11);
  const auto picks = SimulateOperatorPicks(rocks, g, o, rng);
  int real = 0, spurious = 0;
  double s2 = 0;
  for (const auto& p : picks) {
    EXPECT_NEAR(p.sigma_m, o.declared_sigma_px * 0.25, 1e-12);
    EXPECT_NE(p.id, 9999);
    if (p.id >= 1000000000LL) {
      ++spurious;
      continue;
    }
    ++real;
    const Rock& r = rocks[p.id - 1];
    s2 += (p.point_in_world - Eigen::Vector2d(r.x, r.y)).squaredNorm();
  }
  const double n = 1600, p_miss = 1.0 * (n - real) / n;
  EXPECT_NEAR(p_miss, 0.2, 4 * std::sqrt(0.2 * 0.8 / n));
  EXPECT_NEAR(std::sqrt(s2 / (2 * real)) / 0.25, 1.2, 4 * 1.2 / std::sqrt(2.0 * 2 * real));
  EXPECT_NEAR(spurious, 0.1 * real, 1.0);  // expected count, rounded by one draw
  Rng again(11);
  EXPECT_EQ(SimulateOperatorPicks(rocks, g, o, again).size(), picks.size());  // deterministic
  o.miss_rate = 1.5;
  EXPECT_THROW(SimulateOperatorPicks(rocks, g, o, rng), Error);
}

struct DetectorStats {
  int truth = 0, found = 0, detections = 0, matched = 0;
  double rms_m = 0;
};

// Detections against the catalogued rocks of at least `min_d` m in the image;
// a detection is matched within `radius` m of a catalogued rock of any size.
DetectorStats Evaluate(const std::vector<OrbitalRockDetection>& det, const std::vector<Rock>& rocks,
                       const Georef& g, double min_d, double radius) {
  DetectorStats s;
  double e2 = 0;
  for (const auto& r : rocks) {
    if (r.diameter_m < min_d || !g.Contains(r.x, r.y)) continue;
    ++s.truth;
    double best = 1e9;
    for (const auto& d : det) best = std::min(best, (d.landmark.point_in_world - Eigen::Vector2d(r.x, r.y)).norm());
    if (best < radius) {
      ++s.found;
      e2 += best * best;
    }
  }
  for (const auto& d : det) {
    ++s.detections;
    for (const auto& r : rocks)
      if ((d.landmark.point_in_world - Eigen::Vector2d(r.x, r.y)).norm() < radius) {
        ++s.matched;
        break;
      }
  }
  s.rms_m = s.found ? std::sqrt(e2 / s.found) : 0;
  return s;
}

// The automatic detector on a rendered orthoimage (45 deg sun, the paper-like
// rock field): recall of the >= 0.4 m rocks, precision against every
// catalogued rock, position error. Thresholds: measured values (docs/cm.md)
// less a margin for other seeds.
TEST(OrbitalRockDetector, FindsRocksAndShadowsInARenderedOrthoimage) {
  synthetic::SceneOptions so;
  so.size_m = 60;
  so.trajectory.length_m = 20;
  so.rocks.paper_like = true;
  so.rocks.mean_rock_distance_m = 3;
  so.seed = 5;
  const auto scene = synthetic::MakeScene(so);
  const Georef g{-24, 24, 0.25, 192, 192};
  synthetic::OrthoOptions oo;
  Rng rng(2);
  const cv::Mat1w img = synthetic::RenderOrtho(scene, g, oo, rng);
  OrthoInfo info;
  info.georef = g;
  info.sun = {oo.sun_elevation_deg, oo.sun_azimuth_deg};
  OrbitalRockDetectorReport rep;
  const auto det = DetectOrbitalRocks(img, info, OrbitalRockDetectorOptions(), &rep);
  const DetectorStats s = Evaluate(det, scene.catalogue, g, 0.4, 0.6);
  const double recall = 1.0 * s.found / s.truth, precision = 1.0 * s.matched / std::max(1, s.detections);
  std::printf("detector: %d rocks >= 0.4 m, recall %.2f, %d detections, precision %.2f, rms %.2f m, %.0f ms\n", s.truth,
              recall, s.detections, precision, s.rms_m, rep.ms);
  // Measured on this scene: recall 0.65, precision 0.82, rms 0.12 m; the
  // margins absorb changes of the renderer, not of the detector.
  ASSERT_GT(s.truth, 50);
  EXPECT_GE(recall, 0.55);
  EXPECT_GE(precision, 0.7);
  EXPECT_LE(s.rms_m, 0.25);
}

TEST(OrbitalRockDetector, FlatImageHasNoRock) {
  OrthoInfo info;
  info.georef = {0, 32, 0.25, 128, 128};
  Rng rng(1);
  cv::Mat1w img(128, 128);
  for (auto& p : img) p = static_cast<uint16_t>(20000 + rng.Normal(0, 60));
  OrbitalRockDetectorReport rep;
  const auto det = DetectOrbitalRocks(img, info, OrbitalRockDetectorOptions(), &rep);
  // Pure sensor noise (0.3 % of the signal) never reaches min_darkness (4 %).
  EXPECT_TRUE(det.empty());
  EXPECT_FALSE(rep.message.empty());
  EXPECT_THROW(DetectOrbitalRocks(cv::Mat1w(10, 10), info, OrbitalRockDetectorOptions()), Error);
}

}  // namespace
}  // namespace alper::cm
