#include "alper/core/pose.h"

#include <cmath>

namespace alper {

double WrapAngle(double a) {
  if (a > -M_PI && a <= M_PI) return a;  // most calls: no remainder needed
  a = std::remainder(a, 2.0 * M_PI);  // in [-pi, pi]
  if (a <= -M_PI) a += 2.0 * M_PI;
  return a;
}
double DegToRad(double deg) { return deg * M_PI / 180.0; }
double RadToDeg(double rad) { return rad * 180.0 / M_PI; }

Eigen::Matrix2d Pose2::rotation() const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}

Pose2 Pose2::operator*(const Pose2& b_from_c) const {
  const Eigen::Vector2d t = rotation() * b_from_c.translation() + translation();
  return {t.x(), t.y(), WrapAngle(yaw + b_from_c.yaw)};
}

Eigen::Vector2d Pose2::operator*(const Eigen::Vector2d& p) const {
  return rotation() * p + translation();
}

Pose2 Pose2::Inverse() const {
  const Eigen::Vector2d t = -(rotation().transpose() * translation());
  return {t.x(), t.y(), WrapAngle(-yaw)};
}

Pose3::Pose3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t)
    : rotation(q.normalized()), translation(t) {}

Pose3 Pose3::FromMatrix(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  return Pose3(Eigen::Quaterniond(r), m.topRightCorner<3, 1>());
}

Pose3 Pose3::operator*(const Pose3& b_from_c) const {
  return Pose3(rotation * b_from_c.rotation, rotation * b_from_c.translation + translation);
}

Eigen::Vector3d Pose3::operator*(const Eigen::Vector3d& p) const {
  return rotation * p + translation;
}

Pose3 Pose3::Inverse() const {
  const Eigen::Quaterniond inv = rotation.conjugate();
  return Pose3(inv, -(inv * translation));
}

Eigen::Matrix4d Pose3::Matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

double Pose3::Yaw() const {
  const Eigen::Vector3d x_axis = rotation * Eigen::Vector3d::UnitX();
  return std::atan2(x_axis.y(), x_axis.x());
}

Pose2 Pose3::ToPose2() const { return {translation.x(), translation.y(), Yaw()}; }

Eigen::Quaterniond QuaternionFromRpy(double roll, double pitch, double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
}

}  // namespace alper
