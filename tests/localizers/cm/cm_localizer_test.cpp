#include "alper/localizers/cm/cm_localizer.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/testing/cm/harness.h"
#include "alper/localizers/cm/cm_options_io.h"
#include "alper/tests/core/test_dataset.h"

namespace alper::cm {
namespace {

// One scene shared by the tests of this file (DEM rendering is the slow part).
const harness::SceneData& Scene() {
  static const harness::SceneData data = [] {
    synthetic::SceneOptions so;
    so.rocks.paper_like = true;
    so.rocks.mean_rock_distance_m = 4;
    so.trajectory.length_m = 45;
    so.seed = 11;
    synthetic::DemOptions dopt;
    RockExtractionOptions ro;
    ro.sensor_in_level = {dopt.mast_x_m, 0};
    return harness::PrepareScene(so, dopt, ro);
  }();
  return data;
}

CmOptions Options() {
  CmOptions o;
  o.extraction.sensor_in_level = {0.3, 0};
  return o;
}

// A run from the factory along the whole traverse with exact odometry and a
// 5 deg / up to ~10 m initial error: an estimate within 1.25 m (the success bound)
// and 2 deg, its covariance positive, its reason empty.
TEST(CmFactory, RunEstimatesThePose) {
  const auto& d = Scene();
  CmFactory factory(d.candidates, d.scene.catalogue, d.ortho, nullptr, Options());
  EXPECT_EQ(factory.method(), "cm");
  Rng rng(3);
  auto run = factory.NewRun(0, rng);
  // Exact odometry in a frame O rotated and shifted from W.
  const Pose2 odom_from_world(3.0, 4.0, DegToRad(5.0));
  bool estimated = false;
  for (size_t k = 0; k < d.scene.poses.size() && !estimated; ++k) {
    const Pose2 t = d.scene.poses[k].ToPose2();
    loc::LocalizerInput in;
    in.frame = static_cast<int>(k);
    in.world_from_rover = odom_from_world * t;
    in.covariance = Eigen::Vector3d(100, 100, std::pow(DegToRad(5), 2)).asDiagonal();
    in.distance_m = d.scene.distance_m[k];
    const auto e = run->Process(in);
    if (!e.estimated) {
      EXPECT_FALSE(e.reason.empty());
      continue;
    }
    estimated = true;
    EXPECT_LT(std::hypot(e.world_from_rover.x - t.x, e.world_from_rover.y - t.y), 1.25);
    EXPECT_LT(std::abs(RadToDeg(WrapAngle(e.world_from_rover.yaw - t.yaw))), 2.0);
    EXPECT_GT(e.covariance(0, 0), 0);
    EXPECT_GE(e.inliers, 5);
    EXPECT_TRUE(e.reason.empty());
  }
  EXPECT_TRUE(estimated);
}

// Odometry with a systematic drift (5 % scale, 0.15 deg/m, a sign each) and
// the input covariance as campaigns grow it (its systematic part as 1 sigma
// at the distance driven): the local network must keep the landmarks seen a
// few metres apart, whose relative error grows with the distance between
// their observations only, and CM must find the pose. Read from the
// covariance alone, the drift's absolute growth made every landmark "too
// uncertain" a few metres after it was seen, and no run estimated.
TEST(CmFactory, RunUnderSystematicDriftEstimatesThePose) {
  const auto& d = Scene();
  CmFactory factory(d.candidates, d.scene.catalogue, d.ortho, nullptr, Options());
  const double scale = 0.05, rate = DegToRad(0.15);
  int estimated = 0;
  for (const double sign : {1.0, -1.0}) {
    Rng rng(5);
    auto run = factory.NewRun(0, rng);
    Pose2 odo = d.scene.poses[0].ToPose2();
    odo.x += 4;
    odo.y -= 3;
    odo.yaw += DegToRad(5);
    for (size_t k = 0; k < d.scene.poses.size(); ++k) {
      const Pose2 t = d.scene.poses[k].ToPose2();
      if (k > 0) {
        const Pose2 step = d.scene.poses[k - 1].ToPose2().Inverse() * t;
        const double length = std::hypot(step.x, step.y);
        odo = odo * Pose2((1 + sign * scale) * step.x, (1 + sign * scale) * step.y, step.yaw + sign * rate * length);
      }
      const double dist = d.scene.distance_m[k];
      const double sys_xy = scale * dist + 0.5 * rate * dist * dist, sys_yaw = rate * dist;
      loc::LocalizerInput in;
      in.frame = static_cast<int>(k);
      in.world_from_rover = odo;
      in.covariance =
          Eigen::Vector3d(25 + sys_xy * sys_xy, 25 + sys_xy * sys_xy, std::pow(DegToRad(5), 2) + sys_yaw * sys_yaw)
              .asDiagonal();
      in.distance_m = dist;
      in.odometry.known = true;
      in.odometry.scale_sigma = scale;
      in.odometry.heading_rate_sigma = rate;
      const auto e = run->Process(in);
      if (!e.estimated) continue;
      ++estimated;
      EXPECT_LT(std::hypot(e.world_from_rover.x - t.x, e.world_from_rover.y - t.y), 1.25) << "frame " << k;
      EXPECT_LT(std::abs(RadToDeg(WrapAngle(e.world_from_rover.yaw - t.yaw))), 2.0) << "frame " << k;
      break;
    }
  }
  EXPECT_EQ(estimated, 2);
}

// The same runs against the catalogue point-reflected through the site's
// centre (what `alper decoy` does to a dataset): the ground the rover sees
// has no counterpart near its pose, and with the default thresholds no run
// may give a fix, while the true catalogue gives one in most of them.
TEST(CmFactory, AReflectedOrbitalNetworkGivesNoFix) {
  const auto& d = Scene();
  std::vector<Rock> reflected = d.scene.catalogue;
  const double cx = 0.5 * (d.ortho.x0 + d.ortho.x1()), cy = 0.5 * (d.ortho.y0 + d.ortho.y1());
  for (Rock& r : reflected) r.x = 2 * cx - r.x, r.y = 2 * cy - r.y;
  CmFactory truth(d.candidates, d.scene.catalogue, d.ortho, nullptr, Options());
  CmFactory decoy(d.candidates, reflected, d.ortho, nullptr, Options());
  int true_fixes = 0, false_fixes = 0;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    for (CmFactory* f : {&truth, &decoy}) {
      Rng rng(seed);
      auto run = f->NewRun(0, rng);
      Rng noise(100 + seed);
      const Pose2 odom_from_world(noise.Uniform(-7, 7), noise.Uniform(-7, 7), DegToRad(noise.Uniform(-10, 10)));
      for (size_t k = 0; k < d.scene.poses.size(); ++k) {
        loc::LocalizerInput in;
        in.frame = static_cast<int>(k);
        in.world_from_rover = odom_from_world * d.scene.poses[k].ToPose2();
        in.covariance = Eigen::Vector3d(50, 50, std::pow(DegToRad(10), 2)).asDiagonal();
        in.distance_m = d.scene.distance_m[k];
        if (run->Process(in).estimated) {
          ++(f == &truth ? true_fixes : false_fixes);
          break;
        }
      }
    }
  }
  EXPECT_GE(true_fixes, 8);
  EXPECT_EQ(false_fixes, 0);
}

// Bad input through the localiser: no rocks in view (a frame out of the
// cache), an empty orbital network, a NaN-filled DEM, a non-finite pose: no
// estimate and a reason, never a throw or a pose.
TEST(CmLocalizer, BadInputGivesReasons) {
  const auto& d = Scene();
  CmLocalizer empty(d.candidates, std::make_shared<OrbitalNetwork>(), Options());
  loc::LocalizerInput in;
  int attempts = 0, waits = 0;
  for (size_t k = 0; k < d.scene.poses.size(); ++k) {
    in.frame = static_cast<int>(k);
    in.world_from_rover = d.scene.poses[k].ToPose2();
    in.covariance = Eigen::Matrix3d::Identity();
    in.distance_m = d.scene.distance_m[k];
    const auto e = empty.Process(in);
    EXPECT_FALSE(e.estimated);
    if (empty.last_report().attempted) {
      EXPECT_EQ(e.reason, "empty orbital network");
      ++attempts;
    } else if (attempts > 0 && e.reason.rfind("waiting for new landmarks", 0) == 0) {
      // Between attempts the wait says why the last one gave nothing.
      EXPECT_NE(e.reason.find("(last attempt: empty orbital network)"), std::string::npos) << e.reason;
      ++waits;
    }
  }
  EXPECT_GT(attempts, 0);
  EXPECT_GT(waits, 0);
  CmLocalizer nothing(nullptr, std::make_shared<OrbitalNetwork>(), Options());
  Raster nan_dem(Georef{0.5, 6, 0.05, 240, 240}, std::numeric_limits<float>::quiet_NaN());
  in.frame = 0;
  auto e = nothing.ProcessDem(in, nan_dem);
  EXPECT_FALSE(e.estimated);
  EXPECT_EQ(e.reason, "too few landmarks: 0 < 6");
  EXPECT_EQ(nothing.last_report().extraction.message, "no valid DEM pixel");
  e = nothing.Process(in);  // no cache at all: no rock in view
  EXPECT_FALSE(e.estimated);
  in.world_from_rover.x = NAN;
  e = nothing.Process(in);
  EXPECT_FALSE(e.estimated);
  EXPECT_NE(e.reason.find("non-finite"), std::string::npos);
}

TEST(CmCandidates, CacheRoundTripAndReuse) {
  const std::string dir = alper::testing::FreshDir("cmds");
  WriteDataset(dir, alper::testing::TinyDatasetContent());
  const Dataset ds = Dataset::Open(dir);
  int calls = 0;
  const DemProvider dems = [&](int f) {
    ++calls;
    Raster r(Georef{0, 5, 0.05, 100, 200}, 0.f);
    // One 0.5 m dome 3 m ahead in frame 1.
    if (f == 1)
      for (int row = 0; row < 200; ++row)
        for (int col = 0; col < 100; ++col) {
          const double x = (col + 0.5) * 0.05, y = 5 - (row + 0.5) * 0.05;
          const double rho2 = ((x - 3) * (x - 3) + (y - 0.5) * (y - 0.5)) / 0.0625;
          if (rho2 < 1) r.data(row, col) = static_cast<float>(0.25 * std::sqrt(1 - rho2));
        }
    return r;
  };
  RockExtractionOptions o;
  const auto a = LoadOrExtractCandidates(ds, dems, "test-dem", o, false);
  EXPECT_EQ(calls, 3);
  ASSERT_EQ(a->size(), 3u);
  ASSERT_EQ((*a)[1].size(), 1u);
  EXPECT_NEAR((*a)[1][0].point_in_level.x(), 3.0, 0.05);
  const auto b = LoadOrExtractCandidates(ds, dems, "test-dem", o, false);
  EXPECT_EQ(calls, 3);  // from the cache
  EXPECT_EQ((*b)[1][0].point_in_level, (*a)[1][0].point_in_level);  // exact decimals
  o.min_height_m = 0.06;  // other options: another key, extracted again
  LoadOrExtractCandidates(ds, dems, "test-dem", o, false);
  EXPECT_EQ(calls, 6);
}

TEST(CmOptions, JsonRoundTripAndErrors) {
  CmOptions o;
  o.extraction.cell_size_m = 1.2;
  o.matching.index.max_side_m = 14;
  o.network.drift.systematic_per_m = 0.02;
  o.orbital_source = OrbitalSource::kDetector;
  o.detector.scales_px = {0.8, 1.4};
  o.dem_source = DemSource::kDepth;
  o.extraction.ground_model = GroundModel::kQuadratic;
  const nlohmann::json j = ToJson(o);
  EXPECT_EQ(j["extraction"]["ground_model"], "quadratic");
  const CmOptions back = CmOptionsFromJson(j, "test");
  EXPECT_EQ(ToJson(back), j);
  EXPECT_THROW(CmOptionsFromJson({{"extraction", {{"cell_size", 1}}}}, "test"), Error);
  EXPECT_THROW(CmOptionsFromJson({{"matching", {{"min_score", "high"}}}}, "test"), Error);
  EXPECT_THROW(CmOptionsFromJson({{"extraction", {{"cell_size_m", -1.0}}}}, "test"), Error);  // Check()
  EXPECT_THROW(CmOptionsFromJson({{"orbital_source", "guess"}}, "test"), Error);
  auto message = [](const nlohmann::json& j) {
    try {
      CmOptionsFromJson(j, "cfg.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message({{"extraction", {{"ground_model", "spline"}}}}),
            "cfg.json.extraction: key 'ground_model': must be \"planes\" or \"quadratic\", got \"spline\"");
  EXPECT_NE(message({{"extraction", {{"ground_model", 1}}}}).find("ground_model"), std::string::npos);
  const std::string margin_error = message({{"extraction", {{"ground_margin_m", 2.0}}}});
  EXPECT_NE(margin_error.find("ground_margin_m must be in [0, cell_size_m], got 2"), std::string::npos) << margin_error;
  EXPECT_EQ(CmOptionsFromJson({{"extraction", {{"ground_model", "planes"}}}}, "t").extraction.ground_model,
            GroundModel::kPlanes);
}

}  // namespace
}  // namespace alper::cm
