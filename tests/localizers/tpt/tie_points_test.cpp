#include "alper/localizers/tpt/tie_points.h"

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/tests/core/test_dataset.h"

namespace alper::tpt {
namespace {

std::string ErrorOf(const std::string& text) {
  const std::string path = testing::FreshDir("tp") + "/tie_points.csv";
  WriteFileAtomic(path, text);
  try {
    ReadTiePoints(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

constexpr const char* kHeader = "id,kind,x,y,sigma_m,frame,u,v,sigma_px\n";

TEST(TiePoints, WriteReadRoundTripIsExact) {
  TiePointSet set;
  TiePoint a;
  a.id = 7;
  a.has_feature = true;
  a.frame = 3;
  a.point_in_world = {1.0 / 3.0, -12.125};
  a.sigma_m = 0.3;
  a.pixel = {100.25, 200.0 / 7.0};
  a.sigma_px = 12;
  TiePoint b;
  b.id = 9;
  b.point_in_world = {-4.5, 8};
  b.sigma_m = 0.25;
  set.points = {a, b};
  const std::string path = testing::FreshDir("tp") + "/tie_points.csv";
  WriteTiePoints(path, set);
  const TiePointSet back = ReadTiePoints(path);
  ASSERT_EQ(back.points.size(), 2u);
  EXPECT_EQ(back.NumTiePoints(), 1);
  EXPECT_EQ(back.NumOrbitalOnly(), 1);
  EXPECT_EQ(back.Frame(), 3);
  EXPECT_EQ(back.points[0].point_in_world, a.point_in_world);  // shortest exact decimals
  EXPECT_EQ(back.points[0].pixel, a.pixel);
  EXPECT_EQ(back.points[0].sigma_px, 12);
  EXPECT_FALSE(back.points[1].has_feature);
  EXPECT_EQ(back.points[1].point_in_world, b.point_in_world);
}

TEST(TiePoints, AcceptsAHandWrittenFile) {
  const std::string path = testing::FreshDir("tp") + "/operator.csv";
  WriteFileAtomic(path, std::string(kHeader) +
                            "1,tie,10.5,-3.25,0.25,0,320,240,10\n"
                            "2,tie,12,-1,0.5,0,400.5,200,15\n"
                            "\"3\",orbital,20,4,0.3,,,,\n");
  const TiePointSet set = ReadTiePoints(path);
  EXPECT_EQ(set.NumTiePoints(), 2);
  EXPECT_EQ(set.points[2].id, 3);
  EXPECT_EQ(set.points[1].pixel, Eigen::Vector2d(400.5, 200));
}

TEST(TiePoints, BadFilesAreNamedWithLineAndReason) {
  EXPECT_NE(ErrorOf(std::string(kHeader) + "1,rock,0,0,0.25,0,1,1,10\n").find(":2: column 'kind'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(std::string(kHeader) + "1,tie,0,0,0.25,0,1,1,10\n1,orbital,1,1,0.2,,,,\n")
                .find(":3: duplicate id 1"),
            std::string::npos);
  EXPECT_NE(ErrorOf(std::string(kHeader) + "1,tie,0,0,0.25,0,1,1,10\n2,tie,1,1,0.2,4,1,1,10\n")
                .find("all tie-points are picked in one image"),
            std::string::npos);
  EXPECT_NE(ErrorOf(std::string(kHeader) + "1,orbital,0,0,0.25,0,,,\n").find("must be empty"),
            std::string::npos);
  EXPECT_NE(ErrorOf(std::string(kHeader) + "1,tie,0,0,0,0,1,1,10\n").find("sigma_m"),
            std::string::npos);
  EXPECT_NE(ErrorOf("id,x,y\n1,2,3\n").find("kind"), std::string::npos);
}

}  // namespace
}  // namespace alper::tpt
