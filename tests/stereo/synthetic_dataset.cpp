#include "alper/tests/stereo/synthetic_dataset.h"

#include <cmath>

namespace alper::testing {

Pose3 OnGround(const stereo::SyntheticTerrain& terrain, double x, double y, double roll_deg,
               double pitch_deg, double yaw_deg) {
  return Pose3(QuaternionFromRpy(DegToRad(roll_deg), DegToRad(pitch_deg), DegToRad(yaw_deg)),
               Eigen::Vector3d(x, y, terrain.Height(x, y)));
}

DatasetContent SyntheticDatasetContent(const SyntheticDatasetSpec& spec) {
  DatasetContent c;
  c.name = "synthetic";
  c.seed = static_cast<long long>(spec.terrain.seed);
  c.scene = {{"name", "synthetic"}, {"relief", "synthetic"}};
  c.calib.camera = spec.camera;
  c.calib.ptu.push_back({0.0, -25.0, stereo::SyntheticRoverFromCamera(0, -25)});
  for (size_t i = 0; i < spec.world_from_rover.size(); ++i) {
    FramePose p;
    p.frame = static_cast<int>(i);
    p.t = static_cast<double>(i);
    p.world_from_rover = spec.world_from_rover[i];
    p.pan_deg = 0;
    p.tilt_deg = -25;
    c.poses.push_back(p);
    c.odometry.push_back(p);
    const stereo::SyntheticPair pair = stereo::RenderSyntheticPair(
        spec.terrain, spec.camera, p.world_from_rover * c.calib.ptu[0].rover_from_camera);
    c.frames.push_back({pair.left, pair.right, pair.depth});
  }
  // A small orbital map of the same terrain (the stereo tests do not use it).
  c.ortho_info.georef = {-16.0, 16.0, 0.25, 128, 128};
  c.ortho = cv::Mat1w(128, 128);
  for (int r = 0; r < 128; ++r)
    for (int col = 0; col < 128; ++col) {
      const Eigen::Vector2d p = c.ortho_info.georef.PixelToWorld(col, r);
      c.ortho(r, col) = static_cast<uint16_t>(256 * spec.terrain.Albedo(p.x(), p.y()));
    }
  c.dtm = Raster({-16.0, 16.0, 1.0, 32, 32}, 0.f);
  for (int r = 0; r < 32; ++r)
    for (int col = 0; col < 32; ++col) {
      const Eigen::Vector2d p = c.dtm.georef.PixelToWorld(col, r);
      c.dtm.data(r, col) = static_cast<float>(spec.terrain.Height(p.x(), p.y()));
    }
  return c;
}

}  // namespace alper::testing
