#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "alper/core/pose.h"

namespace alper::loc {

// 2D rigid registration (x, y, yaw; no scale) of point correspondences, shared
// by the localisers: CM fits the local rock network to the orbital one, TPT the
// local tie-points to the orbital ones.
//
// Model: point_in_dst = dst_from_src * point_in_src + residual. The residual of
// correspondence i has covariance  dst_covariance_i + R src_covariance_i R^T.

// One correspondence with its uncertainty. Zero covariances mean "unknown":
// FitRigid2d then uses `weight` as an isotropic information (1 / m^2).
struct Correspondence2d {
  Eigen::Vector2d src = Eigen::Vector2d::Zero();  // point in the source frame (m)
  Eigen::Vector2d dst = Eigen::Vector2d::Zero();  // point in the destination frame (m)
  Eigen::Matrix2d src_covariance = Eigen::Matrix2d::Zero();  // m^2, in the source frame
  Eigen::Matrix2d dst_covariance = Eigen::Matrix2d::Zero();  // m^2, in the destination frame
  double weight = 1.0;  // 1/m^2, used only when both covariances are zero
};

// COLMAP-style minimal/closed-form estimator: the weighted Procrustes
// (Umeyama without scale) solution, for use inside RANSAC-like loops.
class Rigid2dEstimator {
 public:
  using X_t = Eigen::Vector2d;  // source point
  using Y_t = Eigen::Vector2d;  // destination point
  using M_t = Pose2;            // dst_from_src
  static constexpr int kMinNumSamples = 2;

  // Appends at most one model; none when the source points are coincident
  // (less than 1e-9 m^2 of spread). `weights` may be empty (all ones).
  static void Estimate(const std::vector<X_t>& src, const std::vector<Y_t>& dst,
                       std::vector<M_t>* models, const std::vector<double>& weights = {});
  // Squared distances |dst_i - model * src_i|^2, in m^2.
  static void Residuals(const std::vector<X_t>& src, const std::vector<Y_t>& dst,
                        const M_t& dst_from_src, std::vector<double>* squared_residuals);
};

struct Rigid2dFitOptions {
  int max_iterations = 10;          // Gauss-Newton iterations after the closed form
  double convergence_rad = 1e-10;   // stop when the yaw update is below this (rad)
  // Scale the covariance by the reduced chi-square chi2 / (2n - 3) when n >= 3,
  // i.e. trust the residuals more than the stated covariances; never shrinks
  // it when `only_inflate` (the stated covariances are a floor).
  bool scale_covariance_by_residuals = false;
  bool only_inflate = true;
  // Pivot of the reported covariance: the estimate is parameterised as the
  // displacement of this source point and the yaw. E.g. the rover position,
  // so that the covariance is the one of the rover pose.
  bool use_pivot = false;
  Eigen::Vector2d pivot_in_src = Eigen::Vector2d::Zero();  // m

  // Throws alper::Error naming the bad member.
  void Check() const;
};

struct Rigid2dFit {
  bool success = false;
  std::string message;             // why not, when !success
  Pose2 dst_from_src;
  // Covariance of (x m, y m, yaw rad) of the fit: (x, y) is the translation of
  // dst_from_src, or the image of the pivot when options.use_pivot.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  double chi2 = 0;                 // sum of squared Mahalanobis residuals
  double rms_m = 0;                // root mean square residual (m)
  int num_correspondences = 0;
  int num_iterations = 0;
};

// Weighted least-squares fit. Closed-form (weighted Procrustes, weights the
// inverse traces of the residual covariances) then Gauss-Newton with the full
// 2x2 residual covariances. Fails (success false, never throws) with fewer than
// 2 correspondences, coincident source points or a singular information matrix.
// Throws on non-finite input or a non positive-semi-definite covariance.
Rigid2dFit FitRigid2d(const std::vector<Correspondence2d>& correspondences,
                      const Rigid2dFitOptions& options = {});

// Covariance of a_from_c = a_from_b * b_from_c, where a_from_b has covariance
// `a_from_b_covariance` of (x, y, yaw) and b_from_c is exact.
Eigen::Matrix3d ComposeCovarianceFixedRight(const Pose2& a_from_b,
                                            const Eigen::Matrix3d& a_from_b_covariance,
                                            const Pose2& b_from_c);

}  // namespace alper::loc
