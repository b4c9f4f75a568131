#include "alper/localizers/tpt/options.h"

#include <gtest/gtest.h>

#include "alper/core/error.h"

namespace alper::tpt {
namespace {

std::string ErrorOf(const nlohmann::json& j) {
  try {
    TptOptionsFromJson(j, "test.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(TptOptions, DefaultsAreValidAndRoundTrip) {
  const TptOptions defaults;
  EXPECT_NO_THROW(defaults.Check());
  const nlohmann::json j = defaults.ToJson();
  EXPECT_EQ(TptOptionsFromJson(j, "round trip").ToJson(), j);
  // Every group and the stereo options are in the JSON.
  for (const char* g : {"operator", "tracker", "measure", "creation", "pose", "stereo"})
    EXPECT_TRUE(j.contains(g)) << g;
}

TEST(TptOptions, ReadsPresentKeysOverDefaults) {
  const TptOptions o = TptOptionsFromJson(
      {{"operator", {{"feature_noise_px", 15.0}, {"num_tie_points", 3}}},
       {"tracker", {{"pyramid_levels", 2}}},
       {"pose", {{"degraded_with_two", false}}},
       {"tie_points_file", "tp.csv"}},
      "test.json");
  EXPECT_EQ(o.operator_sim.feature_noise_px, 15.0);
  EXPECT_EQ(o.operator_sim.num_tie_points, 3);
  EXPECT_EQ(o.tracker.pyramid_levels, 2);
  EXPECT_FALSE(o.pose.degraded_with_two);
  EXPECT_EQ(o.tie_points_file, "tp.csv");
  EXPECT_EQ(o.tracker.template_half_px, TrackerOptions().template_half_px);
}

TEST(TptOptions, RefusesUnknownKeysAtEveryLevel) {
  EXPECT_NE(ErrorOf({{"noise", 3}}).find("unknown TPT option 'noise'"), std::string::npos);
  const std::string nested = ErrorOf({{"tracker", {{"min_znc", 0.5}}}});
  EXPECT_NE(nested.find("'tracker.min_znc'"), std::string::npos) << nested;
  EXPECT_NE(nested.find("min_zncc"), std::string::npos) << "lists the known members: " << nested;
  EXPECT_NE(ErrorOf({{"stereo", {{"disparity", {{"blocksize", 5}}}}}}).find("blocksize"),
            std::string::npos);
}

TEST(TptOptions, RefusesWrongTypesAndValuesNamingTheKey) {
  EXPECT_NE(ErrorOf({{"operator", {{"num_tie_points", "five"}}}}).find("operator.num_tie_points"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"tracker", 3}}).find("'tracker' must be an object"), std::string::npos);
  EXPECT_NE(ErrorOf({{"tracker", {{"min_zncc", 1.5}}}}).find("tracker.min_zncc"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"pose", {{"min_tie_points", 2}}}}).find("pose.min_tie_points"),
            std::string::npos);
  EXPECT_NE(ErrorOf(nlohmann::json::array()).find("must be a JSON object"), std::string::npos);
}

}  // namespace
}  // namespace alper::tpt
