// `stereo-pair` inputs: calibration files, rectification of a non-rectified
// pair, and bad input that must leave nothing behind.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/core/raster.h"
#include "alper/stereo/disparity.h"
#include "alper/stereo/evaluate.h"
#include "alper/stereo/pair.h"
#include "alper/testing/stereo/synthetic.h"
#include "alper/tests/core/test_dataset.h"

namespace alper::stereo {
namespace {
namespace fs = std::filesystem;

std::string ErrorText(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

std::string WriteJson(const std::string& dir, const std::string& name, const nlohmann::json& j) {
  const std::string p = dir + "/" + name;
  SaveJsonFileAtomic(p, j);
  return p;
}

TEST(PairCalibration, MissingKeysAreNamed) {
  const std::string dir = testing::FreshDir("calib");
  const nlohmann::json ok = {{"rectified", true}, {"fx", 500.0}, {"fy", 500.0},
                             {"cx", 320.0}, {"cy", 256.0}, {"baseline_m", 0.2}};
  EXPECT_EQ(ReadPairCalibration(WriteJson(dir, "ok.json", ok)).baseline_m, 0.2);
  for (const char* key : {"rectified", "fx", "cy", "baseline_m"}) {
    nlohmann::json j = ok;
    j.erase(key);
    const std::string p = WriteJson(dir, std::string("no_") + key + ".json", j);
    EXPECT_EQ(ErrorText([&] { ReadPairCalibration(p); }),
              p + ": missing key '" + key + "'");
  }
  nlohmann::json neg = ok;
  neg["baseline_m"] = -0.2;
  const std::string pn = WriteJson(dir, "neg.json", neg);
  EXPECT_NE(ErrorText([&] { ReadPairCalibration(pn); }).find("key 'baseline_m' must be a positive"),
            std::string::npos);
  const nlohmann::json raw = {{"rectified", false},
                              {"left", {{"K", {{500, 0, 320}, {0, 500, 256}, {0, 0, 1}}},
                                        {"distortion", {0, 0, 0, 0, 0}}}},
                              {"right", {{"K", {{500, 0, 320}, {0, 500, 256}, {0, 0, 1}}}}},
                              {"T", {-0.2, 0, 0}}};
  const std::string pr = WriteJson(dir, "raw.json", raw);
  EXPECT_EQ(ErrorText([&] { ReadPairCalibration(pr); }), pr + ": missing key 'right.distortion'");
  nlohmann::json raw2 = raw;
  raw2["right"]["distortion"] = {0, 0, 0, 0};
  const std::string pr2 = WriteJson(dir, "raw2.json", raw2);
  EXPECT_EQ(ErrorText([&] { ReadPairCalibration(pr2); }), pr2 + ": missing key 'R'");
  raw2["R"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 2}};
  const std::string pr3 = WriteJson(dir, "raw3.json", raw2);
  EXPECT_NE(ErrorText([&] { ReadPairCalibration(pr3); }).find("key 'R' must be a rotation"),
            std::string::npos);
}

// A pair whose right camera is rotated by (0.8°, -1.5°, 0.5°) about its x,
// y, z axes: 4-8 px of vertical disparity, far from rectified.
struct RawPair {
  CameraModel camera = SyntheticCamera(320, 256);
  SyntheticPair left_view;
  cv::Mat1b right;
  PairCalibration calib;
};

RawPair MakeRawPair() {
  RawPair p;
  const SyntheticTerrain terrain;
  const Pose3 world_from_left = SyntheticRoverFromCamera(0, -25);
  const Eigen::Quaterniond q = QuaternionFromRpy(DegToRad(0.8), DegToRad(-1.5), DegToRad(0.5));
  const Pose3 left_from_right(q, Eigen::Vector3d(p.camera.baseline_m, 0, 0));
  p.left_view = RenderSyntheticPair(terrain, p.camera, world_from_left);
  p.right = RenderSyntheticPair(terrain, p.camera, world_from_left * left_from_right).left;
  const Pose3 right_from_left = left_from_right.Inverse();
  p.calib.rectified = false;
  const cv::Matx33d k(p.camera.fx, 0, p.camera.cx, 0, p.camera.fy, p.camera.cy, 0, 0, 1);
  p.calib.k_left = p.calib.k_right = k;
  p.calib.distortion_left = p.calib.distortion_right = cv::Mat::zeros(1, 5, CV_64F);
  const Eigen::Matrix3d r = right_from_left.rotation.toRotationMatrix();
  for (int i = 0; i < 9; ++i) p.calib.r_right_from_left.val[i] = r(i / 3, i % 3);
  p.calib.t_right_from_left = {right_from_left.translation.x(), right_from_left.translation.y(),
                               right_from_left.translation.z()};
  return p;
}

TEST(PairRectification, NonRectifiedPairIsRectifiedAndTriangulatesCorrectly) {
  const RawPair raw = MakeRawPair();
  // Given as rectified it is refused: matches are several px apart vertically.
  const RectificationCheck before = MeasureVerticalOffset(raw.left_view.left, raw.right);
  std::printf("raw pair: median |dv| %.2f px over %d matches\n", before.median_abs_dv_px,
              before.matches);
  EXPECT_GT(before.median_abs_dv_px, 2.0);
  const RectifiedPair pair = PreparePair(raw.left_view.left, raw.right, raw.calib, "raw");
  EXPECT_TRUE(pair.was_rectified);
  EXPECT_NEAR(pair.camera.baseline_m, raw.camera.baseline_m, 1e-6);
  const RectificationCheck after = MeasureVerticalOffset(pair.left, pair.right);
  EXPECT_LT(after.median_abs_dv_px, 0.5);
  // Points triangulated in the rectified frame, mapped back into the original
  // left camera (rover_from_camera = identity), hit the true depth map as well
  // as those of the ideal rectified pair of the same scene.
  const PairProducts p = ComputePair(pair, Pose3(), StereoOptions(), "raw");
  ASSERT_TRUE(p.rover.has_value());
  PairCalibration ideal_calib;
  ideal_calib.fx = ideal_calib.fy = raw.camera.fx;
  ideal_calib.cx = raw.camera.cx;
  ideal_calib.cy = raw.camera.cy;
  ideal_calib.baseline_m = raw.camera.baseline_m;
  const PairProducts ideal = ComputePair(
      PreparePair(raw.left_view.left, raw.left_view.right, ideal_calib, "ideal"), Pose3(),
      StereoOptions(), "ideal");
  auto median_rel_error = [&](const PointCloud& cloud, size_t* n) {
    std::vector<double> rel;
    for (const auto& pt : cloud.points) {
      const Eigen::Vector2d uv = raw.camera.Project(pt.cast<double>());
      const float z = SampleBilinear(raw.left_view.depth, uv.x(), uv.y());
      if (std::isfinite(z)) rel.push_back(std::abs(pt.z() - z) / z);
    }
    *n = rel.size();
    std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
    return rel.empty() ? NAN : rel[rel.size() / 2];
  };
  size_t n_raw = 0, n_ideal = 0;
  const double e_raw = median_rel_error(p.rover->cloud, &n_raw);
  const double e_ideal = median_rel_error(ideal.rover->cloud, &n_ideal);
  std::printf("rectified raw pair: %zu points, median relative depth error %.4f; ideal pair: "
              "%zu points, %.4f\n", n_raw, e_raw, n_ideal, e_ideal);
  // Rectification costs a little density at the borders (alpha 0 crops) and
  // adds resampling blur, not a bias: a wrong rotation or baseline gives
  // errors of several %.
  EXPECT_GT(n_raw, 0.8 * n_ideal);
  EXPECT_LT(e_raw, 1.25 * e_ideal + 0.001);
}

TEST(PairBadInput, ClearErrorsAndNothingWritten) {
  const std::string dir = testing::FreshDir("bad");
  const CameraModel cam = SyntheticCamera(320, 256);
  const SyntheticPair s = RenderSyntheticPair(SyntheticTerrain(), cam, SyntheticRoverFromCamera());
  WritePng(dir + "/left.png", s.left);
  WritePng(dir + "/right.png", s.right);
  WritePng(dir + "/small.png", cv::Mat1b(s.right.rowRange(0, 200)));
  { std::ofstream(dir + "/empty.png"); }
  cv::Mat1b shifted(s.right.size(), uchar(0));
  s.right.rowRange(0, 252).copyTo(shifted.rowRange(4, 256));  // 4 px down
  WritePng(dir + "/shifted.png", shifted);
  auto run = [&](const std::string& args, const std::string& out) {
    std::string log;
    const int status = testing::RunAlper("stereo-pair " + args + " --out " + out, &log);
    return std::make_pair(status, log);
  };
  const std::string flags = " --fx 277.128 --cx 159.5 --cy 127.5 --baseline-m 0.2";
  const auto ok = run(dir + "/left.png " + dir + "/right.png" + flags, dir + "/ok");
  EXPECT_EQ(ok.first, 0) << ok.second;
  cv::Mat1f d = ReadExr(dir + "/ok/disparity.exr");
  EXPECT_EQ(d.size(), s.left.size());
  struct Case {
    std::string args, expect;
  };
  const Case cases[] = {
      {dir + "/left.png " + dir + "/small.png" + flags, "left is 320x256 px but right is 320x200 px"},
      {dir + "/left.png " + dir + "/empty.png" + flags, dir + "/empty.png: empty file"},
      {dir + "/left.png " + dir + "/missing.png" + flags, dir + "/missing.png"},
      {dir + "/left.png " + dir + "/shifted.png" + flags, "the pair is given as rectified but"},
      {dir + "/left.png " + dir + "/right.png --fx 277 --cx 159.5", "give --calib CALIB.json"},
      {dir + "/left.png " + dir + "/right.png --calib " + dir + "/nothere.json", "nothere.json"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string out = dir + "/out" + std::to_string(i++);
    const auto r = run(c.args, out);
    EXPECT_EQ(r.first, 1) << c.args;
    EXPECT_NE(r.second.find(c.expect), std::string::npos) << r.second;
    EXPECT_FALSE(fs::exists(out)) << "half-written output for " << c.args;
  }
}

}  // namespace
}  // namespace alper::stereo
