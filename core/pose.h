#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace alper {

// Wraps an angle to (-pi, pi].
double WrapAngle(double angle_rad);
double DegToRad(double deg);
double RadToDeg(double rad);

// A 2D rigid transform (x, y, yaw). Named by the frames it maps between, e.g.
// `world_from_rover` maps rover coordinates into the world frame.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;  // rad, counter-clockwise from +x (east)

  Pose2() = default;
  Pose2(double x_m, double y_m, double yaw_rad) : x(x_m), y(y_m), yaw(yaw_rad) {}

  Eigen::Vector2d translation() const { return {x, y}; }
  Eigen::Matrix2d rotation() const;
  // a_from_c = a_from_b * b_from_c
  Pose2 operator*(const Pose2& b_from_c) const;
  Eigen::Vector2d operator*(const Eigen::Vector2d& point_in_b) const;
  Pose2 Inverse() const;
};

// A 3D rigid transform with a unit quaternion rotation.
struct Pose3 {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Pose3() = default;
  Pose3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t);
  static Pose3 FromMatrix(const Eigen::Matrix4d& m);

  Pose3 operator*(const Pose3& b_from_c) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& point_in_b) const;
  Pose3 Inverse() const;
  Eigen::Matrix4d Matrix() const;

  // Heading of the body x axis projected on the ground plane, rad from +x.
  double Yaw() const;
  // The planar pose (x, y, yaw) of this 3D pose.
  Pose2 ToPose2() const;
};

// Roll-pitch-yaw (z-y'-x'' intrinsic, the rover convention) to a quaternion.
Eigen::Quaterniond QuaternionFromRpy(double roll_rad, double pitch_rad, double yaw_rad);

}  // namespace alper
