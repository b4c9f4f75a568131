#include "alper/core/pose.h"

#include <cmath>

#include <gtest/gtest.h>

#include "alper/core/rng.h"

namespace alper {
namespace {

TEST(Pose2, ComposeThenInverseIsIdentity) {
  Rng rng(7);
  for (int i = 0; i < 100; ++i) {
    const Pose2 a(rng.Uniform(-50, 50), rng.Uniform(-50, 50), rng.Uniform(-M_PI, M_PI));
    const Pose2 id = a * a.Inverse();
    EXPECT_NEAR(id.x, 0.0, 1e-12);
    EXPECT_NEAR(id.y, 0.0, 1e-12);
    EXPECT_NEAR(id.yaw, 0.0, 1e-12);
  }
}

TEST(Pose2, CompositionMapsPointsLikeTheProduct) {
  const Pose2 world_from_rover(10.0, -3.0, M_PI / 2);  // facing north
  const Pose2 rover_from_sensor(1.0, 0.0, M_PI / 2);   // 1 m ahead, looking left
  const Eigen::Vector2d p_sensor(2.0, 0.0);
  const Eigen::Vector2d direct = world_from_rover * (rover_from_sensor * p_sensor);
  const Eigen::Vector2d composed = (world_from_rover * rover_from_sensor) * p_sensor;
  EXPECT_NEAR((direct - composed).norm(), 0.0, 1e-12);
  // 1 m ahead of a rover facing north is 1 m north; then 2 m to the west.
  EXPECT_NEAR(direct.x(), 8.0, 1e-12);
  EXPECT_NEAR(direct.y(), -2.0, 1e-12);
}

TEST(Pose2, WrapAngleStaysInHalfOpenInterval) {
  EXPECT_NEAR(WrapAngle(3 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(WrapAngle(-M_PI), M_PI, 1e-12);
  EXPECT_NEAR(WrapAngle(2 * M_PI + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(WrapAngle(-0.1), -0.1, 1e-15);
}

TEST(Pose3, ComposeInverseAndMatrixAgree) {
  Rng rng(11);
  for (int i = 0; i < 50; ++i) {
    const Pose3 a(QuaternionFromRpy(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3),
                                    rng.Uniform(-3, 3)),
                  Eigen::Vector3d(rng.Uniform(-9, 9), rng.Uniform(-9, 9), rng.Uniform(-1, 1)));
    const Pose3 b(QuaternionFromRpy(rng.Uniform(-1, 1), 0.2, 0.5), Eigen::Vector3d(1, 2, 3));
    const Eigen::Vector3d p(rng.Uniform(-5, 5), rng.Uniform(-5, 5), rng.Uniform(-5, 5));
    EXPECT_NEAR(((a * b) * p - a * (b * p)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((a.Inverse() * (a * p) - p).norm(), 0.0, 1e-12);
    const Eigen::Vector4d ph(p.x(), p.y(), p.z(), 1.0);
    EXPECT_NEAR(((a.Matrix() * ph).head<3>() - a * p).norm(), 0.0, 1e-12);
    const Pose3 back = Pose3::FromMatrix(a.Matrix());
    EXPECT_NEAR((back * p - a * p).norm(), 0.0, 1e-12);
  }
}

TEST(Pose3, YawOfATiltedRoverIsItsGroundHeading) {
  const double yaw = DegToRad(30);
  const Pose3 world_from_rover(QuaternionFromRpy(DegToRad(5), DegToRad(-8), yaw),
                               Eigen::Vector3d(4, 5, 6));
  // Roll does not move the x axis; pitch tilts it in its vertical plane.
  EXPECT_NEAR(world_from_rover.Yaw(), yaw, 1e-12);
  const Pose2 flat = world_from_rover.ToPose2();
  EXPECT_DOUBLE_EQ(flat.x, 4.0);
  EXPECT_DOUBLE_EQ(flat.y, 5.0);
}

TEST(Frames, OpenCvCameraLookingAlongRoverXSeesAheadAtPositiveZ) {
  // rover_from_camera for a camera looking forward: camera z = rover x,
  // camera x (right) = rover -y, camera y (down) = rover -z.
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Pose3 rover_from_camera = Pose3::FromMatrix(m);
  const Eigen::Vector3d ahead_left_low = rover_from_camera.Inverse() * Eigen::Vector3d(5, 1, -1);
  EXPECT_NEAR(ahead_left_low.z(), 5.0, 1e-12);   // forward
  EXPECT_NEAR(ahead_left_low.x(), -1.0, 1e-12);  // left of centre: negative x
  EXPECT_NEAR(ahead_left_low.y(), 1.0, 1e-12);   // below: positive y
}

}  // namespace
}  // namespace alper
