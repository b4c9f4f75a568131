// Matching a mosaic against the orbital orthoimage: accuracy under the three
// sun elevations of Table 1, sub-pixel refinement, the score-map analysis
// (spread and ambiguous optima) and bad input (no estimate, with the reason).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "alper/core/rng.h"
#include "alper/localizers/dicor/dicor.h"
#include "alper/testing/dicor/synthetic.h"

namespace alper::dicor {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// One 64 m site, its orbital orthoimage (sun 45 deg) and the rover's view
// of a 12 m straight drive near the centre, under three suns.
struct Site {
  synth::Terrain terrain;
  synth::OrbitalImage orbital;
  std::vector<Pose2> drive;  // true poses, 0.3 m apart
};

const Site& TheSite() {
  static const Site* site = [] {
    auto* s = new Site;
    synth::TerrainOptions t;
    t.size_m = 64;
    t.seed = 11;
    s->terrain = synth::MakeTerrain(t);
    s->orbital = synth::MakeOrbital(s->terrain, synth::Render(s->terrain, {45, 135}), {});
    for (int i = 0; i <= 40; ++i) s->drive.emplace_back(-8.0 + 0.3 * i, -3.0 + 0.05 * i, 0.17);
    return s;
  }();
  return *site;
}

// Mosaic of the drive seen under `sun`, placed with every pose shifted by
// `offset` (the input error).
Mosaic DriveMosaic(double sun_elevation_deg, const Eigen::Vector2d& offset, const DicorOptions& o) {
  const Site& s = TheSite();
  const cv::Mat1f radiance = synth::Render(s.terrain, {sun_elevation_deg, 135});
  const synth::LocalOrthoMaker maker(s.terrain, radiance, {});
  std::vector<PreparedFrame> frames;
  for (size_t i = 0; i < s.drive.size(); i += 4)  // one every 1.2 m, as the buffer keeps them
    frames.push_back(PrepareFrame(static_cast<int>(i), maker.Make(s.drive[i], 100 + i),
                                  o.preprocess, o.local_noise_dn));
  std::vector<MosaicLayer> layers;
  for (size_t k = 0; k < frames.size(); ++k) {
    Pose2 input = s.drive[4 * k];
    input.x += offset.x();
    input.y += offset.y();
    layers.push_back({&frames[k], input});
  }
  return BuildMosaic(layers, s.orbital.georef, o.search.coarse_factor);
}

// The orbital reference; with `coarse_sample_px` its coarse variance map
// (as the DICOR factory builds it), without it the variances computed per
// sample and shift.
OrbitalReference Orbital(const DicorOptions& o, int coarse_sample_px = 0) {
  const Site& s = TheSite();
  return OrbitalReference(Preprocess(o.preprocess, s.orbital.image, {}, 0.25, s.orbital.noise_sigma_dn),
                          s.orbital.georef, o.search.coarse_factor, coarse_sample_px);
}

// The drive's mosaic matched with a +-window_m window.
MatchReport MatchDrive(double sun_elevation_deg, const Eigen::Vector2d& offset, double window_m,
                       const DicorOptions& o = DicorOptions()) {
  MatchReport r;
  MatchMosaic(o.search, o.analysis, Orbital(o), DriveMosaic(sun_elevation_deg, offset, o), window_m, window_m, &r);
  return r;
}

// The coarse search as campaigns run it (the variance map, 8 shifts of a
// row scored at once) gives the coarse map and the estimate of the plain
// search (one shift at a time, variances from the integral images), to the
// bit.
TEST(DicorMatch, TheBatchedCoarseSearchScoresAsTheShiftByShiftOne) {
  const DicorOptions o;
  const Mosaic m = DriveMosaic(45, {3.1, -2.3}, o);
  // Windows whose rows end on every kind of remainder: none, one shift
  // (scored alone), several (a batch overlapping the previous one).
  std::set<int> remainders;
  for (const double window_m : {12.0, 13.0, 14.0, 15.0}) {
    SCOPED_TRACE(window_m);
    MatchReport batched, plain;
    ASSERT_TRUE(MatchMosaic(o.search, o.analysis, Orbital(o, o.search.coarse_sample_px), m, window_m, window_m,
                            &batched))
        << batched.reason;
    ASSERT_TRUE(MatchMosaic(o.search, o.analysis, Orbital(o), m, window_m, window_m, &plain)) << plain.reason;
    ASSERT_EQ(batched.coarse_map.size(), plain.coarse_map.size());
    ASSERT_GT(batched.coarse_map.total(), 64u);  // a window of many 8-shift batches
    remainders.insert(plain.coarse_map.cols % 8);
    int finite = 0;
    for (int r = 0; r < plain.coarse_map.rows; ++r)
      for (int c = 0; c < plain.coarse_map.cols; ++c) {
        const float a = batched.coarse_map(r, c), b = plain.coarse_map(r, c);
        ASSERT_TRUE(a == b || (std::isnan(a) && std::isnan(b)))
            << "shift (" << r << ", " << c << "): " << a << " vs " << b;
        finite += std::isfinite(a);
      }
    EXPECT_GT(finite, 500);
    EXPECT_EQ(batched.shift_m.x(), plain.shift_m.x());
    EXPECT_EQ(batched.shift_m.y(), plain.shift_m.y());
  }
  EXPECT_TRUE(remainders.count(1)) << "no window ends its rows on a single shift";
  EXPECT_TRUE(std::any_of(remainders.begin(), remainders.end(), [](int k) { return k >= 2; }))
      << "no window ends its rows on an overlapping batch";
}

// The heading search's screen: the unturned coarse mosaic screens exactly as
// MatchMosaic's coarse search (same best score, median and cell), and a
// mosaic turned by 10 deg about a point screens best where the turn puts it.
TEST(DicorMatch, TheScreenIsTheCoarseSearchOfTheTurnedMosaic) {
  const DicorOptions o;
  const OrbitalReference orb = Orbital(o, o.search.coarse_sample_px);
  const Mosaic m = DriveMosaic(45, {3.1, -2.3}, o);
  MatchReport full;
  ASSERT_TRUE(MatchMosaic(o.search, o.analysis, orb, m, 8, 8, &full)) << full.reason;
  const CoarseMosaic coarse = MakeCoarseMosaic(m, o.search.coarse_factor);
  CoarseScreen screen;
  ASSERT_TRUE(ScreenMosaic(o.search, orb, coarse, 8, 8, &screen)) << screen.reason;
  double best = -1;
  for (const float v : full.coarse_map)
    if (std::isfinite(v)) best = std::max(best, double(v));
  EXPECT_EQ(screen.peak, best);
  EXPECT_EQ(screen.median, full.analysis.median);
  EXPECT_EQ(screen.shifts, static_cast<int>(full.coarse_map.total()));
  EXPECT_LT((screen.shift_m - full.shift_m).norm(), 1.0);
  // Placed 10 deg off about the drive's middle, then turned back by the screen.
  const Site& s = TheSite();
  const Eigen::Vector2d about = s.drive[20].translation();
  const synth::LocalOrthoMaker maker(s.terrain, synth::Render(s.terrain, {45, 135}), {});
  std::vector<PreparedFrame> frames;
  for (size_t i = 0; i < s.drive.size(); i += 4)
    frames.push_back(PrepareFrame(static_cast<int>(i), maker.Make(s.drive[i], 100 + i), o.preprocess, o.local_noise_dn));
  const Pose2 turn = Pose2(about.x(), about.y(), 0) * Pose2(0, 0, DegToRad(10)) * Pose2(-about.x(), -about.y(), 0);
  std::vector<MosaicLayer> layers;
  for (size_t k = 0; k < frames.size(); ++k) layers.push_back({&frames[k], turn * s.drive[4 * k]});
  const CoarseMosaic off = MakeCoarseMosaic(BuildMosaic(layers, s.orbital.georef, o.search.coarse_factor),
                                            o.search.coarse_factor);
  CoarseScreen back, wrong;
  ASSERT_TRUE(ScreenMosaic(o.search, orb, TurnCoarseMosaic(off, orb, about, DegToRad(-10)), 4, 4, &back));
  ASSERT_TRUE(ScreenMosaic(o.search, orb, off, 4, 4, &wrong));
  EXPECT_LT(back.shift_m.norm(), 0.75) << back.shift_m.transpose();
  EXPECT_GT(back.peak, wrong.peak + 0.1) << "turned back " << back.peak << ", as placed " << wrong.peak;
}

TEST(DicorMatch, RecoversTheInputOffsetUnderEverySunOfTable1) {
  for (double el : {20.0, 45.0, 90.0}) {
    for (const Eigen::Vector2d& offset : {Eigen::Vector2d(7.3, -12.1), Eigen::Vector2d(-15.6, 4.4)}) {
      const MatchReport r = MatchDrive(el, offset, 20.0);
      ASSERT_TRUE(r.found) << el << ": " << r.reason;
      const double error = (r.shift_m + offset).norm();
      // One orbital pixel (0.25 m) is the target median; a single good case
      // must do at least that.
      EXPECT_LT(error, 0.25) << "sun " << el << " deg, offset " << offset.transpose();
      EXPECT_EQ(r.analysis.reject_reason, "") << "sun " << el;
      // The covariance must cover the error it claims to bound (3 sigma).
      EXPECT_LT(error, 3 * r.analysis.max_sigma_m + 0.05);
      EXPECT_GT(r.fine_samples, 30);
    }
  }
}

TEST(DicorMatch, SubPixelRefinementBeatsTheGrid) {
  // Offsets with every quarter of a pixel: a grid answer errs by 0.09 m on
  // average over them, the refined one must do better.
  double sum = 0, grid = 0;
  int n = 0;
  for (double fx : {0.0, 0.0625, 0.125, 0.1875})
    for (double fy : {0.0, 0.09, 0.16}) {
      const Eigen::Vector2d offset(3.0 + fx, -2.0 + fy);
      const MatchReport r = MatchDrive(45, offset, 5.0);
      ASSERT_TRUE(r.found) << r.reason;
      sum += (r.shift_m + offset).norm();
      const Eigen::Vector2d rounded = (-offset / 0.25).array().round() * 0.25;
      grid += (rounded + offset).norm();
      ++n;
    }
  EXPECT_LT(sum / n, 0.08);
  EXPECT_LT(sum / n, grid / n + 0.01) << "no better than rounding to the grid";
}

TEST(DicorMatch, NoSystematicOffsetOfHalfAPixel) {
  // The signed error, averaged over offsets that cover a pixel in both axes
  // and both signs: a half-pixel slip in a georef convention anywhere in
  // frame preparation, mosaic placement, sample grid or sub-pixel step would
  // show as 0.125 m along an axis; noise and the scene leave < 0.03 m (an
  // eighth of a pixel; measured (0.009, -0.005) m).
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int n = 0;
  for (double fx : {-0.125, 0.0, 0.0625, 0.125, 0.1875})
    for (double fy : {-0.16, 0.0, 0.09, 0.16}) {
      const Eigen::Vector2d offset(-2.0 + fx, 3.0 + fy);
      const MatchReport r = MatchDrive(45, offset, 5.0);
      ASSERT_TRUE(r.found) << r.reason;
      sum += r.shift_m + offset;
      ++n;
    }
  const Eigen::Vector2d mean = sum / n;
  std::printf("mean signed error over %d offsets: (%.4f, %.4f) m\n", n, mean.x(), mean.y());
  EXPECT_LT(std::abs(mean.x()), 0.03) << "mean signed error " << mean.transpose() << " m";
  EXPECT_LT(std::abs(mean.y()), 0.03) << "mean signed error " << mean.transpose() << " m";
}

TEST(DicorMatch, AnEmptyMosaicGivesNoEstimate) {
  const Site& s = TheSite();
  const DicorOptions o;
  const OrbitalReference orbital(
      Preprocess(o.preprocess, s.orbital.image, {}, 0.25, s.orbital.noise_sigma_dn),
      s.orbital.georef, 2);
  MatchReport r;
  EXPECT_FALSE(MatchMosaic(o.search, o.analysis, orbital, Mosaic(), 10, 10, &r));
  EXPECT_NE(r.reason.find("no valid pixel"), std::string::npos) << r.reason;
}

TEST(DicorMatch, AWindowLeavingTheOrbitalMapGivesNoEstimate) {
  // Input poses 60 m east of the truth: the mosaic and a +-5 m window lie
  // beyond the 64 m map.
  const MatchReport r = MatchDrive(45, Eigen::Vector2d(60, 0), 5.0);
  EXPECT_FALSE(r.found);
  EXPECT_NE(r.reason.find("leaves the orbital map"), std::string::npos) << r.reason;
}

TEST(DicorMatch, APartlyOutsideWindowIsClippedAndSaysSo) {
  // 20 m east: the +-30 m window reaches beyond the map's east edge.
  const MatchReport r = MatchDrive(45, Eigen::Vector2d(20, 0), 30.0);
  ASSERT_TRUE(r.found) << r.reason;
  EXPECT_TRUE(r.window_clipped);
  EXPECT_LT((r.shift_m + Eigen::Vector2d(20, 0)).norm(), 0.25);
}

TEST(DicorMatch, ATexturelessOrbitalPatchGivesNoEstimate) {
  const Site& s = TheSite();
  DicorOptions o;
  // The orbital map flattened to its mean (plus its noise) over 40 m x 40 m
  // around the drive, as a dust-covered plain would be.
  cv::Mat1f flat = s.orbital.image.clone();
  Rng rng(5);
  const float mean = static_cast<float>(cv::mean(flat)[0]);
  const Eigen::Vector2d c = s.orbital.georef.WorldToPixel(-2.0, -2.0);
  for (int r = std::max(0, int(c.y()) - 80); r < std::min(flat.rows, int(c.y()) + 80); ++r)
    for (int k = std::max(0, int(c.x()) - 80); k < std::min(flat.cols, int(c.x()) + 80); ++k)
      flat(r, k) = mean + static_cast<float>(rng.Normal(0, s.orbital.noise_sigma_dn));
  const OrbitalReference orbital(Preprocess(o.preprocess, flat, {}, 0.25, s.orbital.noise_sigma_dn),
                                 s.orbital.georef, 2);
  const cv::Mat1f radiance = synth::Render(s.terrain, {45, 135});
  const synth::LocalOrthoMaker maker(s.terrain, radiance, {});
  const PreparedFrame f = PrepareFrame(0, maker.Make(s.drive[20], 1), o.preprocess, o.local_noise_dn);
  const Mosaic m = BuildMosaic({{&f, s.drive[20]}}, s.orbital.georef, 2);
  MatchReport r;
  o.search.min_mosaic_samples = 0;  // one acquisition is enough to look
  EXPECT_FALSE(MatchMosaic(o.search, o.analysis, orbital, m, 6, 6, &r));
  EXPECT_NE(r.reason.find("textureless"), std::string::npos) << r.reason;
}

// The orbital reference of `image` and a mosaic cut from `local_image` (the
// same ground as the rover sees it) along a drive, plus independent noise.
struct Constructed {
  OrbitalReference orbital;
  std::vector<PreparedFrame> frames;
  Mosaic mosaic;
};

Constructed CutFromImage(const cv::Mat1f& image, const cv::Mat1f& local_image, const Georef& g,
                         const Eigen::Vector2d& offset, const DicorOptions& o) {
  Constructed c;
  c.orbital = OrbitalReference(Preprocess(o.preprocess, image, {}, g.resolution_m, 0.01), g, 2);
  Rng rng(9);
  std::vector<Pose2> poses;
  for (int i = 0; i < 8; ++i) poses.emplace_back(-6.0 + 1.2 * i, 0.0, 0.0);
  for (size_t k = 0; k < poses.size(); ++k) {
    LocalOrtho l;
    l.image = Raster({0.0, 7.0, 0.25, 52, 56}, kNaN);
    for (int r = 0; r < 56; ++r)
      for (int col = 0; col < 52; ++col) {
        const Eigen::Vector2d p = l.image.georef.PixelToWorld(col, r);
        if (p.norm() < 1.0 || p.norm() > 12.0 || std::abs(p.y()) > 0.6 * p.x()) continue;
        const Eigen::Vector2d w = poses[k] * p;
        const Eigen::Vector2d px = g.WorldToPixel(w.x(), w.y());
        l.image.data(r, col) =
            SampleBilinear(local_image, px.x(), px.y()) + static_cast<float>(rng.Normal(0, 0.01));
      }
    c.frames.push_back(PrepareFrame(static_cast<int>(k), l, o.preprocess, 0.01));
  }
  std::vector<MosaicLayer> layers;
  for (size_t k = 0; k < poses.size(); ++k) {
    Pose2 in = poses[k];
    in.x += offset.x();
    in.y += offset.y();
    layers.push_back({&c.frames[k], in});
  }
  c.mosaic = BuildMosaic(layers, g, 2);
  return c;
}

TEST(DicorMatch, ASpreadOptimumAlongALinearFeatureIsRejected) {
  // Paper 4.3.3: a contrasted river bed dominating ground whose texture the
  // rover and the orbiter do not see alike (here: independent textures of
  // the same strength). A 2.5 m dark channel runs east-west along the drive;
  // the score barely changes along it.
  const Georef g{-40.0, 40.0, 0.25, 320, 320};
  cv::Mat1f orbital_img(320, 320), rover_img(320, 320);
  Rng rng(3);
  for (int r = 0; r < 320; ++r)
    for (int c = 0; c < 320; ++c) {
      const double y = g.PixelToWorld(c, r).y() - 3.0;
      const double channel = std::abs(y) < 1.25 ? std::cos(M_PI * y / 2.5) : 0.0;
      const double bed = 1.0 - 0.5 * channel * channel;
      orbital_img(r, c) = static_cast<float>(bed + rng.Normal(0, 0.06));
      rover_img(r, c) = static_cast<float>(bed + rng.Normal(0, 0.06));
    }
  const DicorOptions o;
  const Constructed c = CutFromImage(orbital_img, rover_img, g, Eigen::Vector2d(1.7, -2.2), o);
  MatchReport r;
  MatchMosaic(o.search, o.analysis, c.orbital, c.mosaic, 6, 6, &r);
  ASSERT_TRUE(r.found) << r.reason;
  EXPECT_NE(r.analysis.reject_reason, "") << "a spread optimum must be rejected";
  std::printf("spread optimum: %s; lobe %.1f m^2, elongation %.1f, distinctness %.2f\n",
              r.analysis.reject_reason.c_str(), r.analysis.lobe_area_m2,
              r.analysis.lobe_elongation, r.analysis.distinctness);
  // Across the channel (y) the position is known; along it (x) it is not:
  // the covariance says so.
  EXPECT_GT(r.analysis.covariance(0, 0), 4 * r.analysis.covariance(1, 1));
  EXPECT_LT(std::abs(r.shift_m.y() - 2.2), 0.25);
}

TEST(DicorMatch, ARepeatedPatternIsAmbiguous) {
  // Ground with a 3 m periodic pattern (dunes, ripples): several optima score
  // the same.
  const Georef g{-40.0, 40.0, 0.25, 320, 320};
  cv::Mat1f img(320, 320);
  Rng rng(4);
  for (int r = 0; r < img.rows; ++r)
    for (int c = 0; c < img.cols; ++c) {
      const Eigen::Vector2d p = g.PixelToWorld(c, r);
      img(r, c) = static_cast<float>(std::sin(2 * M_PI * p.x() / 3.0) * std::sin(2 * M_PI * p.y() / 3.0) +
                                     rng.Normal(0, 0.05));
    }
  const DicorOptions o;
  const Constructed c = CutFromImage(img, img, g, Eigen::Vector2d(4.1, 2.3), o);
  MatchReport r;
  MatchMosaic(o.search, o.analysis, c.orbital, c.mosaic, 8, 8, &r);
  ASSERT_TRUE(r.found) << r.reason;
  EXPECT_NE(r.analysis.reject_reason.find("ambiguous"), std::string::npos)
      << r.analysis.reject_reason << " (distinctness " << r.analysis.distinctness << ")";
}

}  // namespace
}  // namespace alper::dicor
