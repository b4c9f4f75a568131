#include <cmath>
#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/stereo/options.h"

namespace alper::stereo {
namespace {

std::string ErrorOf(const StereoOptions& o) {
  try {
    o.Check();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(StereoOptions, DefaultsAreValid) {
  StereoOptions o;
  EXPECT_NO_THROW(o.Check());
  EXPECT_EQ(o.CoarseFactor(), 5);  // 0.25 m orbital cells of 5 cm DEM cells
}

TEST(StereoOptions, CheckNamesTheMemberAndValue) {
  StereoOptions o;
  o.disparity.num_disparities = 40;
  EXPECT_NE(ErrorOf(o).find("disparity.num_disparities = 40"), std::string::npos) << ErrorOf(o);
  o = {};
  o.disparity.block_size = 4;
  EXPECT_NE(ErrorOf(o).find("disparity.block_size = 4"), std::string::npos);
  o = {};
  o.disparity.mode = "fast";
  EXPECT_NE(ErrorOf(o).find("disparity.mode = fast"), std::string::npos);
  o = {};
  o.dem.cell_m = 0.07;  // does not divide 0.25 m
  EXPECT_NE(ErrorOf(o).find("dem.cell_m = 0.07"), std::string::npos);
  o = {};
  o.dem.size_x_m = 12.1;
  EXPECT_NE(ErrorOf(o).find("dem.size_x_m = 12.1"), std::string::npos);
  o = {};
  o.cloud.max_depth_sigma_m = 0;
  EXPECT_NE(ErrorOf(o).find("cloud.max_depth_sigma_m = 0"), std::string::npos);
}

TEST(StereoOptions, KeyChangesWithEveryParameterAndIsStable) {
  const StereoOptions base;
  EXPECT_EQ(base.Key(), StereoOptions().Key());
  EXPECT_EQ(base.Key().size(), 12u);
  auto differs = [&](StereoOptions o) { return o.Key() != base.Key(); };
  StereoOptions o;
  o.disparity.p2 += 1;
  EXPECT_TRUE(differs(o));
  o = {};
  o.disparity.pad_left = !o.disparity.pad_left;
  EXPECT_TRUE(differs(o));
  o = {};
  o.cloud.max_depth_sigma_m *= 1.5;
  EXPECT_TRUE(differs(o));
  o = {};
  o.dem.fill_max_cells = 9;
  EXPECT_TRUE(differs(o));
  o = {};
  o.ortho.min_valid_fraction = 0.5;
  EXPECT_TRUE(differs(o));
}

TEST(StereoOptions, JsonRoundTripAndUnknownKeys) {
  StereoOptions o;
  o.disparity.mode = "sgbm";
  o.dem.cell_m = 0.125;
  o.dem.size_x_m = 10;
  const StereoOptions back = StereoOptions::FromJson(o.ToJson(), "opts.json");
  EXPECT_EQ(back.Key(), o.Key());
  // A partial file keeps the other defaults.
  const StereoOptions partial =
      StereoOptions::FromJson({{"dem", {{"cell_m", 0.125}}}}, "opts.json");
  EXPECT_EQ(partial.dem.cell_m, 0.125);
  EXPECT_EQ(partial.disparity.block_size, StereoOptions().disparity.block_size);
  try {
    StereoOptions::FromJson({{"dem", {{"cell_size", 0.1}}}}, "opts.json");
    FAIL() << "unknown key accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("opts.json: unknown stereo option 'dem.cell_size'"),
              std::string::npos);
  }
  EXPECT_THROW(StereoOptions::FromJson({{"dem", {{"cell_m", "fine"}}}}, "opts.json"), Error);
}

TEST(StereoOptions, DerivedRanges) {
  DisparityOptions d;  // num_disparities 0: from min_depth_m 1.2
  EXPECT_EQ(d.NumDisparities(554.26, 0.2), 96);  // 92.4 px rounded up to 16
  // A calibration no camera has: named, not an integer overflow.
  for (const auto& [fx, b] : {std::pair{1e300, 0.2}, std::pair{554.26, 1e300}, std::pair{554.26, -0.2},
                              std::pair{std::nan(""), 0.2}}) {
    try {
      d.NumDisparities(fx, b);
      ADD_FAILURE() << fx << " " << b;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("px of disparity; expected (0, 4096]"), std::string::npos) << e.what();
    }
  }
  CloudOptions c;  // σZ <= 0.2 m with σd = 0.25 px: Z <= sqrt(0.2 · 110.85 / 0.25)
  EXPECT_NEAR(c.MaxDepth(554.26, 0.2), 9.417, 1e-3);
}

}  // namespace
}  // namespace alper::stereo
