#include "alper/localizers/common/uncertainty.h"

#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>

#include "alper/core/error.h"

namespace alper::loc {
namespace {

// Standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
double NormalQuantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                             -2.759285104469687e+02, 1.383577518672690e+02,
                             -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                             -1.556989798598866e+02, 6.680131188771972e+01,
                             -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                             -2.400758277161838e+00, -2.549732539343734e+00,
                             4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                             2.445134137142996e+00, 3.754408661907416e+00};
  const double pl = 0.02425;
  if (p < pl) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - pl) return -NormalQuantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

}  // namespace

Eigen::Matrix2d PointCovarianceInWorld(const Pose2& world_from_rover,
                                       const Eigen::Matrix3d& pose_covariance,
                                       const Eigen::Vector2d& point_in_rover,
                                       const Eigen::Matrix2d& point_covariance_in_rover) {
  const Eigen::Matrix2d r = world_from_rover.rotation();
  const Eigen::Vector2d rp = r * point_in_rover;
  Eigen::Matrix<double, 2, 3> j;
  j << 1, 0, -rp.y(), 0, 1, rp.x();
  return j * pose_covariance * j.transpose() + r * point_covariance_in_rover * r.transpose();
}

double MaxSigma(const Eigen::Matrix2d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(covariance);
  return std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
}

double Chi2Quantile(int dof, double p) {
  if (dof < 1) throw Error("Chi2Quantile: dof must be >= 1, got " + std::to_string(dof));
  if (!(p > 0 && p < 1)) throw Error("Chi2Quantile: p must be in (0, 1), got " + std::to_string(p));
  if (dof == 2) return -2.0 * std::log1p(-p);
  if (dof == 1) {
    const double z = NormalQuantile(0.5 + 0.5 * p);
    return z * z;
  }
  const double k = dof, z = NormalQuantile(p), s = 2.0 / (9.0 * k);
  const double v = 1.0 - s + z * std::sqrt(s);
  return k * v * v * v;
}

}  // namespace alper::loc
