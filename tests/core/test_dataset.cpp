#include "alper/tests/core/test_dataset.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>


namespace alper::testing {

std::string FreshDir(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = info ? std::string(info->test_suite_name()) + "." + info->name() : "x";
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  ("alper_test_" + std::to_string(::getpid())) / test / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

int RunAlper(const std::string& args, std::string* output) {
  const std::string log = FreshDir("alper_log") + "/out.txt";
  const std::string cmd = std::string(ALPER_BINARY_DIR) + "/apps/alper " + args + " > " + log + " 2>&1";
  const int status = WEXITSTATUS(std::system(cmd.c_str()));
  if (output) {
    std::ifstream in(log);
    *output = std::string(std::istreambuf_iterator<char>(in), {});
  }
  return status;
}

DatasetContent TinyDatasetContent() {
  DatasetContent c;
  c.name = "tiny";
  c.seed = 3;
  c.scene = {{"name", "tiny"}, {"relief", "flat"}};
  cv::RNG pixels(3);  // seeded: every call returns the same content
  c.calib.camera = {64, 48, 50.0, 50.0, 31.5, 23.5, 0.2, true};
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  m(2, 3) = 1.0;  // mast
  c.calib.ptu.push_back({0.0, 0.0, Pose3::FromMatrix(m)});
  for (int f = 0; f < 3; ++f) {
    FramePose p;
    p.frame = f;
    p.t = f * 1.0;
    p.world_from_rover = Pose3(QuaternionFromRpy(0, 0, 0.1 * f), Eigen::Vector3d(0.3 * f, 0, 0));
    c.poses.push_back(p);
    p.world_from_rover.translation.x() *= 1.02;
    c.odometry.push_back(p);
    DatasetContent::Frame fr;
    fr.left = cv::Mat1b(48, 64);
    fr.right = cv::Mat1b(48, 64);
    pixels.fill(fr.left, cv::RNG::UNIFORM, 0, 256);
    pixels.fill(fr.right, cv::RNG::UNIFORM, 0, 256);
    fr.depth = cv::Mat1f(48, 64, 5.0f);
    fr.depth.rowRange(0, 10).setTo(NAN);  // sky
    c.frames.push_back(fr);
  }
  c.rocks = {{1, 2.0, 1.0, 0.0, 0.4, 0.2}, {2, -3.0, 4.5, 0.01, 0.8, 0.35}};
  c.ortho_info.georef = {-8.0, 8.0, 0.25, 64, 64};
  c.ortho_info.sun = {45.0, 135.0};
  c.ortho = cv::Mat1w(64, 64);
  pixels.fill(c.ortho, cv::RNG::UNIFORM, 0, 65536);
  c.dtm = Raster({-8.0, 8.0, 1.0, 16, 16}, 0.f);
  for (int r = 0; r < 16; ++r)
    for (int col = 0; col < 16; ++col) c.dtm.data(r, col) = 0.01f * static_cast<float>(r - col);
  return c;
}

}  // namespace alper::testing
