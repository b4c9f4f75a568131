#pragma once

#include <Eigen/Core>

#include "alper/core/pose.h"

namespace alper::loc {

// Covariance in the world frame of point_in_world = world_from_rover *
// point_in_rover, when the pose (x, y, yaw) has covariance `pose_covariance`
// and the point has covariance `point_covariance_in_rover` (first order).
Eigen::Matrix2d PointCovarianceInWorld(const Pose2& world_from_rover,
                                       const Eigen::Matrix3d& pose_covariance,
                                       const Eigen::Vector2d& point_in_rover,
                                       const Eigen::Matrix2d& point_covariance_in_rover);

// Largest 1-sigma extent of a 2D covariance (sqrt of its largest eigenvalue).
double MaxSigma(const Eigen::Matrix2d& covariance);

// Quantile of the chi-square distribution: exact for 1 and 2 degrees of
// freedom (z^2, -2 ln(1 - p)), Wilson-Hilferty beyond (relative error < 1 %
// for p in [0.5, 0.9999]). p in (0, 1).
double Chi2Quantile(int dof, double p);

}  // namespace alper::loc
