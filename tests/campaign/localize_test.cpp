#include "alper/campaign/localize.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/localizers/registry.h"
#include "alper/tests/core/test_dataset.h"

namespace alper::campaign {
namespace {

// 40 frames, 0.3 m apart heading east; the odometry over-reads distance by 3 %.
std::string WriteDriftingTraverse() {
  DatasetContent c = alper::testing::TinyDatasetContent();
  const auto frame = c.frames[0];
  c.frames.clear();
  c.poses.clear();
  c.odometry.clear();
  for (int i = 0; i < 40; ++i) {
    FramePose p;
    p.frame = i;
    p.t = i;
    p.world_from_rover = Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.3 * i, 0, 0));
    c.poses.push_back(p);
    p.world_from_rover.translation.x() *= 1.03;
    c.odometry.push_back(p);
    c.frames.push_back(frame);
  }
  const std::string dir = alper::testing::FreshDir("traverse");
  WriteDataset(dir, c);
  return dir;
}

TEST(Localize, DeadReckoningFollowsTheDatasetOdometryDrift) {
  const Dataset d = Dataset::Open(WriteDriftingTraverse());
  NoiseConfig noise;  // no initial error: the drift alone
  LocalizeSummary s;
  const auto results = LocalizeAlong(d, "dr", nlohmann::json::object(), noise, 1, 1.25, &s);
  ASSERT_EQ(results.size(), 40u);
  EXPECT_EQ(s.estimates, 40);
  // 3 % of 11.7 m driven.
  EXPECT_NEAR(s.final_input_error_m, 0.03 * 0.3 * 39, 1e-9);
  EXPECT_NEAR(s.distance_m, 0.3 * 39, 1e-9);
  // dr's fixes are its input, so navigation is dead reckoning too.
  EXPECT_NEAR(s.final_navigation_error_m, s.final_input_error_m, 1e-12);
  // With the truth's increments there is no drift.
  LocalizeAlong(d, "dr", nlohmann::json::object(), noise, 1, 1.25, &s, /*use_odometry=*/false);
  EXPECT_NEAR(s.final_input_error_m, 0.0, 1e-9);
}

// A localiser registered at run time, the way a method outside the tree
// would be: answers the ground truth of its frame.
class Oracle : public loc::Localizer {
 public:
  explicit Oracle(std::vector<Pose2> truth) : truth_(std::move(truth)) {}
  loc::LocalizerEstimate Process(const loc::LocalizerInput& in) override {
    loc::LocalizerEstimate e;
    e.frame = in.frame;
    e.estimated = true;
    e.world_from_rover = truth_.at(static_cast<size_t>(in.frame));
    e.covariance = Eigen::Matrix3d::Identity() * 1e-6;
    return e;
  }

 private:
  std::vector<Pose2> truth_;
};

class OracleFactory : public loc::LocalizerFactory {
 public:
  explicit OracleFactory(const Dataset& d) {
    for (const FramePose& p : d.poses()) truth_.push_back(p.world_from_rover.ToPose2());
  }
  std::string method() const override { return "oracle"; }
  std::unique_ptr<loc::Localizer> NewRun(int, Rng&) const override { return std::make_unique<Oracle>(truth_); }

 private:
  std::vector<Pose2> truth_;
};

TEST(Registry, AMethodRegisteredAtRunTimeRunsLikeTheBuiltInOnes) {
  loc::Method m;
  m.name = "oracle";
  m.description = "the ground truth";
  m.stop_at_first_estimate = false;
  m.make_factory = [](const Dataset& d, const nlohmann::json&, const std::string&) {
    return std::unique_ptr<loc::LocalizerFactory>(std::make_unique<OracleFactory>(d));
  };
  EXPECT_THROW(loc::FindMethod("oracle"), Error);
  loc::RegisterMethod(m);
  EXPECT_EQ(loc::Methods().back().name, "oracle");
  EXPECT_EQ(loc::FindMethod("oracle").default_options(), nlohmann::json::object());
  try {
    loc::RegisterMethod(m);
    ADD_FAILURE() << "a second 'oracle' was registered";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'oracle' is already registered"), std::string::npos) << e.what();
  }
  try {
    loc::FindMethod("nav");
    ADD_FAILURE() << "an unknown method was found";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("known: dr, cm, dicor, tpt, oracle"), std::string::npos) << e.what();
  }

  const Dataset d = Dataset::Open(WriteDriftingTraverse());
  NoiseConfig noise;
  noise.initial_offset_m = 3;
  LocalizeSummary s;
  const auto results = LocalizeAlong(d, "oracle", nlohmann::json::object(), noise, 1, 1.25, &s);
  ASSERT_EQ(results.size(), 40u);
  EXPECT_EQ(s.estimates, 40);
  EXPECT_NEAR(s.max_error_m, 0.0, 1e-9);
  EXPECT_NEAR(s.final_navigation_error_m, 0.0, 1e-9);
  EXPECT_GT(s.final_input_error_m, 0.3);  // the input was 3 m off and drifting
}

// `alper localize --out O` writes into an empty or new folder, or replaces
// an earlier localisation of the same dataset there; a folder holding
// anything else is refused and left as it was.
TEST(LocalizeCommand, NeverOverwritesAnUnrelatedFolder) {
  const std::string data = WriteDriftingTraverse();
  const std::string out = alper::testing::FreshDir("loc") + "/out";
  std::string log;
  ASSERT_EQ(alper::testing::RunAlper("localize --method dr --no-plot " + data + " --out " + out, &log), 0) << log;
  ASSERT_EQ(alper::testing::RunAlper("localize --method dr --no-plot " + data + " --out " + out, &log), 0)
      << "a rerun replaces its own results: " << log;
  const std::string mine = alper::testing::FreshDir("mine");
  std::ofstream(mine + "/notes.txt") << "my notes";
  std::ofstream(mine + "/dr.csv") << "my table";
  EXPECT_NE(alper::testing::RunAlper("localize --method dr --no-plot " + data + " --out " + mine, &log), 0);
  EXPECT_NE(log.find(mine + ": not empty and holds no earlier `alper localize`"), std::string::npos) << log;
  EXPECT_EQ(ReadTextFile(mine + "/dr.csv"), "my table");
  EXPECT_FALSE(std::filesystem::exists(mine + "/summary.json"));
}

// Errors that no rover has (infinite, negative, NaN) are named arguments,
// not a fit that fails on a non-finite correspondence.
TEST(LocalizeCommand, RefusesNonFiniteOrNegativeErrors) {
  const std::string data = WriteDriftingTraverse();
  const std::string out = alper::testing::FreshDir("loc") + "/out";
  std::string log;
  for (const char* bad : {"--initial-heading-deg inf", "--initial-offset-m -1", "--step-error-m nan"}) {
    EXPECT_NE(alper::testing::RunAlper(std::string("localize --method dr --no-plot ") + data + " --out " + out +
                                           " " + bad, &log), 0) << bad;
    EXPECT_NE(log.find(std::string(bad).substr(0, std::string(bad).find(' ')) + ": Value"), std::string::npos)
        << bad << ": " << log;
  }
}

TEST(Localize, InitialErrorIsTheSameRollForEveryMethodAndSeed) {
  const Dataset d = Dataset::Open(WriteDriftingTraverse());
  NoiseConfig noise;
  noise.initial_offset_m = 4;
  const auto a = LocalizeAlong(d, "dr", nlohmann::json::object(), noise, 7, 1.25, nullptr, false);
  const auto b = LocalizeAlong(d, "dr", nlohmann::json::object(), noise, 7, 1.25, nullptr, false);
  const auto c = LocalizeAlong(d, "dr", nlohmann::json::object(), noise, 8, 1.25, nullptr, false);
  EXPECT_EQ(a[0].input.x, b[0].input.x);
  EXPECT_NE(a[0].input.x, c[0].input.x);
  EXPECT_NEAR(a[0].input_error_xy_m, 4.0, 1e-9);
  const std::string out = alper::testing::FreshDir("out") + "/dr.csv";
  WriteFrameResults(out, a);
  const CsvTable t = CsvTable::Read(out);
  EXPECT_EQ(t.num_rows(), 40u);
  EXPECT_NEAR(t.GetDouble(39, t.Column("error_xy_m")), a[39].error_xy_m, 1e-12);
}

}  // namespace
}  // namespace alper::campaign
