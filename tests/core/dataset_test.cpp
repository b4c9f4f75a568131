#include "alper/core/dataset.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>

#include <gtest/gtest.h>

#include "alper/core/decoy.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/tests/core/test_dataset.h"

namespace fs = std::filesystem;

namespace alper {
namespace {

using alper::testing::FreshDir;
using alper::testing::TinyDatasetContent;

std::string WriteTiny(const std::string& name = "ds") {
  const std::string dir = FreshDir(name);
  WriteDataset(dir, TinyDatasetContent());
  return dir;
}

// Problems of a dataset as "file: reason" lines.
std::string Problems(const std::string& dir) {
  std::string s;
  for (const auto& p : CheckDataset(dir)) s += p.file + ": " + p.reason + "\n";
  return s;
}

// Rewrites a file of the dataset (and leaves the manifest stale, as a
// corruption would).
void Replace(const std::string& dir, const std::string& rel, const std::string& from,
             const std::string& to) {
  std::string text = ReadTextFile(dir + "/" + rel);
  const auto pos = text.find(from);
  ASSERT_NE(pos, std::string::npos) << from;
  text.replace(pos, from.size(), to);
  std::ofstream(dir + "/" + rel, std::ios::binary | std::ios::trunc) << text;
}

TEST(Dataset, WriterReaderRoundTrip) {
  const DatasetContent c = TinyDatasetContent();
  const std::string dir = WriteTiny();
  EXPECT_EQ(Problems(dir), "");
  const Dataset d = Dataset::Open(dir);
  EXPECT_EQ(d.name(), "tiny");
  ASSERT_EQ(d.frame_count(), 3);
  for (int f = 0; f < 3; ++f) {
    const auto& a = d.poses()[f].world_from_rover;
    const auto& b = c.poses[f].world_from_rover;
    EXPECT_LT((a.translation - b.translation).norm(), 1e-15);
    EXPECT_LT(a.rotation.angularDistance(b.rotation), 1e-15);
    EXPECT_EQ(cv::norm(d.LoadLeft(f), c.frames[f].left, cv::NORM_INF), 0.0);
    const cv::Mat1f depth = d.LoadDepth(f);
    EXPECT_TRUE(std::isnan(depth(0, 0)));
    EXPECT_FLOAT_EQ(depth(20, 20), 5.0f);
  }
  EXPECT_NEAR(d.odometry()[2].world_from_rover.translation.x(), 0.612, 1e-12);
  ASSERT_EQ(d.rocks().size(), 2u);
  EXPECT_DOUBLE_EQ(d.rocks()[1].diameter_m, 0.8);
  EXPECT_TRUE(d.ortho_info().georef == c.ortho_info.georef);
  EXPECT_DOUBLE_EQ(d.ortho_info().sun.azimuth_deg, 135.0);
  EXPECT_EQ(cv::norm(d.LoadOrtho(), c.ortho, cv::NORM_INF), 0.0);
  const Raster dtm = d.LoadDtm();
  EXPECT_FLOAT_EQ(dtm.SampleNearest(-7.5, 7.5), 0.0f);
  // The left camera of frame 0 sits 1 m above the rover origin and looks along x.
  const Pose3 world_from_camera = d.WorldFromCamera(0, d.poses()[0].world_from_rover);
  EXPECT_NEAR((world_from_camera * Eigen::Vector3d(0, 0, 2) - Eigen::Vector3d(2, 0, 1)).norm(), 0,
              1e-12);
}

TEST(Dataset, SunDirectionFollowsCompassAzimuth) {
  const SunAngles east_low{0.0, 90.0};
  EXPECT_NEAR((east_low.DirectionToSun() - Eigen::Vector3d(1, 0, 0)).norm(), 0, 1e-12);
  const SunAngles zenith{90.0, 0.0};
  EXPECT_NEAR((zenith.DirectionToSun() - Eigen::Vector3d(0, 0, 1)).norm(), 0, 1e-12);
}

TEST(Dataset, IncompleteManifestIsRefused) {
  const std::string dir = WriteTiny();
  Replace(dir, "manifest.json", "\"complete\": true", "\"complete\": false");
  EXPECT_NE(Problems(dir).find("manifest.json: the dataset is not complete"), std::string::npos);
  EXPECT_THROW(Dataset::Open(dir), Error);
  fs::remove(dir + "/manifest.json");
  EXPECT_NE(Problems(dir).find("manifest.json: file not found"), std::string::npos);
}

// A manifest claiming 2^31 - 1 frames is refused at once, and check looks
// only for the frames the poses know (it ran 113 s into bad_alloc).
TEST(Dataset, AnAbsurdFrameCountIsRefusedQuickly) {
  const std::string dir = WriteTiny();
  const std::string text = ReadTextFile(dir + "/manifest.json");
  const std::string count = "\"frame_count\": " + std::to_string(TinyDatasetContent().poses.size());
  ASSERT_NE(text.find(count), std::string::npos);
  Replace(dir, "manifest.json", count, "\"frame_count\": 2147483647");
  const std::string p = Problems(dir);
  EXPECT_NE(p.find("manifest.json: key 'frame_count' must be in [0, 1000000], got 2147483647"), std::string::npos)
      << p;
  EXPECT_THROW(Dataset::Open(dir), Error);
  Replace(dir, "manifest.json", "\"frame_count\": 2147483647", "\"frame_count\": 900000");
  const auto problems = CheckDataset(dir);
  EXPECT_LT(problems.size(), 10u) << "only the mismatch, not 900000 missing frames";
  EXPECT_NE(Problems(dir).find("frame_count 900000"), std::string::npos) << Problems(dir);
}

TEST(Dataset, CheckNamesEveryCorruptedFile) {
  const std::string dir = WriteTiny();
  Replace(dir, "rover/poses.csv", "0,0,0,0,0,1,0,0,0,0,0", "0,0,0,zero,0,1,0,0,0,0,0");
  fs::resize_file(dir + "/rover/frames/000001/depth.exr", 100);
  fs::remove(dir + "/rover/frames/000002/right.png");
  Replace(dir, "orbital/ortho.json", "\"width\": 64", "\"width\": 65");
  const std::string p = Problems(dir);
  EXPECT_NE(p.find("rover/poses.csv: 178 bytes, manifest says 175"), std::string::npos) << p;
  EXPECT_NE(p.find("rover/poses.csv: line 2: column 'y': 'zero' is not a number"),
            std::string::npos) << p;
  EXPECT_NE(p.find("rover/frames/000001/depth.exr: 100 bytes, manifest says"), std::string::npos) << p;
  EXPECT_NE(p.find("rover/frames/000001/depth.exr: not a readable EXR file"), std::string::npos) << p;
  EXPECT_NE(p.find("rover/frames/000002/right.png: listed in manifest.json but missing"),
            std::string::npos) << p;
  EXPECT_NE(p.find("orbital/ortho.png: 64x64 px, ortho.json says 65x64"), std::string::npos) << p;
}

TEST(Dataset, CheckFindsContractViolationsInValidFiles) {
  // Each case rewrites one file validly formatted but against the contract,
  // then refreshes the manifest so only the violation is reported.
  struct Case {
    std::string file, from, to, expected;
  };
  const std::vector<Case> cases = {
      {"rover/poses.csv", "2,2,0.6", "3,2,0.6", "rover/poses.csv: line 4: frame 3, expected 2"},
      {"rover/calib.json", "\"rectified\": true", "\"rectified\": false",
       "rover/calib.json: key 'rectified' is false; the stereo pipeline needs rectified pairs"},
      {"orbital/ortho.json", "\"gsd_blur_px\": 0.0", "\"gsd_blur_px\": -1.0",
       "orbital/ortho.json: key 'gsd_blur_px' must be a finite number >= 0, got -1"},
      // Not frame 0 by wrapping around.
      {"rover/poses.csv", "0,0,0", "4294967296,0,0", "rover/poses.csv: line 2: frame 4294967296, expected 0"},
      {"rover/calib.json", "\"baseline_m\": 0.2", "\"baseline_m\": \"20cm\"",
       "rover/calib.json: key 'baseline_m' must be a number, got string"},
      {"orbital/rocks.csv", "2,-3", "1,-3", "orbital/rocks.csv: line 3: duplicate rock id 1"},
      // Finite but beyond any planet: the fits downstream would lose every digit.
      {"rover/poses.csv", "2,2,0.6", "2,2,1e300", "rover/poses.csv: line 4: column 'x' = 1e+300, expected within +-1e7 m"},
      {"orbital/rocks.csv", "2,-3", "2,-3e300", "orbital/rocks.csv: line 3: column 'x' = -3e+300, expected within +-1e7 m"},
      {"rover/odometry.csv", "id,", "id,", ""},  // placeholder replaced below
  };
  for (size_t i = 0; i + 1 < cases.size(); ++i) {
    const auto& c = cases[i];
    const std::string dir = WriteTiny("case" + std::to_string(i));
    Replace(dir, c.file, c.from, c.to);
    nlohmann::json m = LoadJsonFile(dir + "/manifest.json");
    WriteManifest(dir, m, m["frame_count"].get<int>());
    const std::string p = Problems(dir);
    EXPECT_NE(p.find(c.expected), std::string::npos) << "case " << i << ":\n" << p;
    EXPECT_THROW(Dataset::Open(dir), Error);
  }
  // Frame images the pipeline cannot read: colour, 16-bit (each of the
  // frame's size, so that only the decoding can tell), corrupt data.
  for (const int type : {CV_8UC3, CV_16UC1}) {
    const std::string d = WriteTiny("badpng" + std::to_string(type));
    const cv::Mat1b left = ReadPngGray8(d + "/" + DatasetPaths::Left(1));
    cv::Mat bad(left.size(), type, cv::Scalar::all(100));
    WritePng(d + "/" + DatasetPaths::Left(1), bad);
    nlohmann::json m = LoadJsonFile(d + "/manifest.json");
    WriteManifest(d, m, m["frame_count"].get<int>());
    EXPECT_NE(Problems(d).find("rover/frames/000001/left.png"), std::string::npos) << type << ":\n" << Problems(d);
  }
  {
    // Compressed data flipped in the middle, the chunks' framing intact.
    const std::string d = WriteTiny("corruptidat");
    const std::string p = d + "/" + DatasetPaths::Left(1);
    std::string bytes = ReadTextFile(p);
    for (size_t i = bytes.size() / 3; i < bytes.size() / 3 + 40; ++i) bytes[i] = static_cast<char>(~bytes[i]);
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
    nlohmann::json m = LoadJsonFile(d + "/manifest.json");
    WriteManifest(d, m, m["frame_count"].get<int>());
    EXPECT_NE(Problems(d).find("rover/frames/000001/left.png: cannot decode PNG (corrupt data)"), std::string::npos)
        << Problems(d);
  }
  // A depth map with a negative value.
  const std::string dir = WriteTiny("negdepth");
  DatasetContent c = TinyDatasetContent();
  c.frames[1].depth(30, 7) = -1.f;
  WriteDataset(dir, c);
  EXPECT_NE(Problems(dir).find("rover/frames/000001/depth.exr: pixel (7, 30) has depth -1"),
            std::string::npos);
  // A DTM with a hole.
  c = TinyDatasetContent();
  c.dtm.data(3, 3) = NAN;
  WriteDataset(dir, c);
  EXPECT_NE(Problems(dir).find("orbital/dtm.exr: contains NaN"), std::string::npos);
}

TEST(Dataset, AlperCheckExitStatusAndListing) {
  const std::string dir = WriteTiny();
  std::string text;
  EXPECT_EQ(testing::RunAlper("check " + dir, &text), 0) << text;
  EXPECT_NE(text.find("valid dataset"), std::string::npos);
  fs::remove(dir + "/rover/frames/000000/left.png");
  EXPECT_EQ(testing::RunAlper("check " + dir, &text), 1);
  EXPECT_NE(text.find("rover/frames/000000/left.png: listed in manifest.json but missing"),
            std::string::npos) << text;
  EXPECT_NE(text.find("2 problem(s)"), std::string::npos) << text;
}

// A decoy keeps the rover's data and reflects the orbital map through its
// centre: each orbital pixel and rock is where its reflection was, the result
// is a valid dataset, and a folder that holds anything is refused untouched.
TEST(Decoy, ReflectsTheOrbitalMapAndKeepsTheRover) {
  const std::string dir = WriteTiny("decoy_src");
  const Dataset src = Dataset::Open(dir);
  const std::string out = FreshDir("decoy_out") + "/decoy";
  WriteDecoyDataset(src, out);
  EXPECT_EQ(Problems(out), "");
  const Dataset d = Dataset::Open(out);
  EXPECT_EQ(d.name(), "decoy");
  EXPECT_EQ(d.manifest()["decoy_of"], src.name());
  const Georef& g = src.ortho_info().georef;
  const double cx = 0.5 * (g.x0 + g.x1()), cy = 0.5 * (g.y0 + g.y1());
  ASSERT_EQ(d.rocks().size(), src.rocks().size());
  for (size_t i = 0; i < d.rocks().size(); ++i) {
    EXPECT_DOUBLE_EQ(d.rocks()[i].x, 2 * cx - src.rocks()[i].x);
    EXPECT_DOUBLE_EQ(d.rocks()[i].y, 2 * cy - src.rocks()[i].y);
    EXPECT_EQ(d.rocks()[i].diameter_m, src.rocks()[i].diameter_m);
  }
  const cv::Mat1w a = src.LoadOrtho(), b = d.LoadOrtho();
  const Raster da = src.LoadDtm(), db = d.LoadDtm();
  for (const auto& [c, r] : {std::pair{0, 0}, std::pair{3, 7}, std::pair{a.cols - 1, 2}}) {
    EXPECT_EQ(b(r, c), a(a.rows - 1 - r, a.cols - 1 - c));
    // The pixel's world centre is the reflection of its source pixel's.
    const Eigen::Vector2d p = g.PixelToWorld(c, r), q = g.PixelToWorld(a.cols - 1 - c, a.rows - 1 - r);
    EXPECT_NEAR(p.x() + q.x(), 2 * cx, 1e-9);
    EXPECT_NEAR(p.y() + q.y(), 2 * cy, 1e-9);
  }
  EXPECT_EQ(db.data(1, 2), da.data(da.data.rows - 2, da.data.cols - 3));
  for (int f = 0; f < src.frame_count(); ++f) {
    EXPECT_EQ(cv::norm(d.LoadLeft(f), src.LoadLeft(f), cv::NORM_INF), 0);
    EXPECT_EQ(d.poses()[f].world_from_rover.translation, src.poses()[f].world_from_rover.translation);
  }
  const std::string before = ReadTextFile(out + "/orbital/rocks.csv");
  EXPECT_THROW(WriteDecoyDataset(src, out), Error);
  EXPECT_EQ(ReadTextFile(out + "/orbital/rocks.csv"), before);
  // The source untouched: its hard-linked files were not written through.
  EXPECT_EQ(Problems(dir), "");
  EXPECT_EQ(Dataset::Open(dir).rocks()[0].x, src.rocks()[0].x);
}

}  // namespace
}  // namespace alper
