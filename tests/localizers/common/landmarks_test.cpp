#include "alper/localizers/common/landmarks.h"

#include <fstream>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/tests/core/test_dataset.h"

namespace alper::loc {
namespace {

TEST(Landmarks, RoundTripIsExact) {
  const std::string dir = alper::testing::FreshDir("lm");
  const std::vector<OrbitalLandmark> in = {{7, {1.0 / 3.0, -12.125}, 0.25}, {1000000001, {-40.5, 3e-7}, 0.375}};
  WriteLandmarks(dir + "/landmarks.csv", in);
  const auto out = ReadLandmarks(dir + "/landmarks.csv");
  ASSERT_EQ(out.size(), in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].id, in[i].id);
    EXPECT_EQ(out[i].point_in_world, in[i].point_in_world);  // shortest round-trip decimals
    EXPECT_EQ(out[i].sigma_m, in[i].sigma_m);
  }
}

TEST(Landmarks, BadFilesNameTheLine) {
  const std::string dir = alper::testing::FreshDir("bad");
  auto write = [&](const std::string& text) {
    std::ofstream(dir + "/l.csv") << text;
    return dir + "/l.csv";
  };
  try {
    ReadLandmarks(write("id,x,y,sigma_m\n1,0,0,0.2\n1,1,1,0.2\n"));
    FAIL() << "duplicate id accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(":3: duplicate id 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadLandmarks(write("id,x,y,sigma_m\n1,0,0,0\n")), Error);       // sigma 0
  EXPECT_THROW(ReadLandmarks(write("id,x,y,sigma_m\n1,nan,0,0.2\n")), Error);   // position
  EXPECT_THROW(ReadLandmarks(write("id,x,y\n1,0,0\n")), Error);                 // columns
  EXPECT_THROW(ReadLandmarks(dir + "/missing.csv"), Error);
  EXPECT_TRUE(ReadLandmarks(write("id,x,y,sigma_m\n")).empty());                // an empty network is valid
}

}  // namespace
}  // namespace alper::loc
