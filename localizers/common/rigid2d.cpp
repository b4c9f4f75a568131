#include "alper/localizers/common/rigid2d.h"

#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "alper/core/error.h"

namespace alper::loc {
namespace {

Eigen::Vector2d Perp(const Eigen::Vector2d& v) { return {-v.y(), v.x()}; }

Eigen::Matrix2d Rotation(double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}

bool AllFinite(const Correspondence2d& c) {
  return c.src.allFinite() && c.dst.allFinite() && c.src_covariance.allFinite() &&
         c.dst_covariance.allFinite() && std::isfinite(c.weight);
}

void CheckPsd(const Eigen::Matrix2d& m, size_t index, const char* what) {
  const double tol = 1e-12 * (1.0 + m.cwiseAbs().maxCoeff());
  if (std::abs(m(0, 1) - m(1, 0)) > 1e-9 * (1.0 + m.cwiseAbs().maxCoeff()))
    throw Error("FitRigid2d: correspondence " + std::to_string(index) + ": " + what +
                " is not symmetric");
  // The smaller eigenvalue of a symmetric 2x2, in closed form (an eigen
  // solver per correspondence was a quarter of CM's refinement).
  const double half_trace = 0.5 * (m(0, 0) + m(1, 1)), half_diff = 0.5 * (m(0, 0) - m(1, 1));
  const double emin = half_trace - std::sqrt(half_diff * half_diff + m(0, 1) * m(1, 0));
  if (emin < -tol)
    throw Error("FitRigid2d: correspondence " + std::to_string(index) + ": " + what +
                " is not positive semi-definite (eigenvalue " + std::to_string(emin) + ")");
}

// Information (inverse covariance) of a residual; `weight` when no covariance
// is given; tiny regularisation of rank-deficient covariances.
Eigen::Matrix2d Information(const Correspondence2d& c, const Eigen::Matrix2d& r) {
  const bool has_cov = !c.src_covariance.isZero(0) || !c.dst_covariance.isZero(0);
  if (!has_cov) return c.weight * Eigen::Matrix2d::Identity();
  Eigen::Matrix2d cov = c.dst_covariance + r * c.src_covariance * r.transpose();
  cov += 1e-12 * Eigen::Matrix2d::Identity();
  return cov.inverse();
}

double ScalarWeight(const Correspondence2d& c) {
  const double tr = c.src_covariance.trace() + c.dst_covariance.trace();
  return tr > 0 ? 2.0 / tr : c.weight;
}

}  // namespace

void Rigid2dEstimator::Estimate(const std::vector<X_t>& src, const std::vector<Y_t>& dst,
                                std::vector<M_t>* models, const std::vector<double>& weights) {
  const size_t n = src.size();
  if (n < 2 || dst.size() != n || (!weights.empty() && weights.size() != n)) return;
  double wsum = 0;
  Eigen::Vector2d ps = Eigen::Vector2d::Zero(), qs = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    wsum += w;
    ps += w * src[i];
    qs += w * dst[i];
  }
  if (!(wsum > 0)) return;
  ps /= wsum;
  qs /= wsum;
  double sdot = 0, scross = 0, spread = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    const Eigen::Vector2d a = src[i] - ps, b = dst[i] - qs;
    sdot += w * a.dot(b);
    scross += w * (a.x() * b.y() - a.y() * b.x());
    spread += w * a.squaredNorm();
  }
  if (spread / wsum < 1e-9) return;  // coincident source points: yaw unobservable
  const double yaw = std::atan2(scross, sdot);
  const Eigen::Vector2d t = qs - Rotation(yaw) * ps;
  models->push_back(Pose2(t.x(), t.y(), yaw));
}

void Rigid2dEstimator::Residuals(const std::vector<X_t>& src, const std::vector<Y_t>& dst,
                                 const M_t& dst_from_src, std::vector<double>* squared_residuals) {
  squared_residuals->resize(src.size());
  for (size_t i = 0; i < src.size(); ++i)
    (*squared_residuals)[i] = (dst[i] - dst_from_src * src[i]).squaredNorm();
}

void Rigid2dFitOptions::Check() const {
  if (max_iterations < 0)
    throw Error("Rigid2dFitOptions: max_iterations must be >= 0, got " +
                std::to_string(max_iterations));
  if (!(convergence_rad > 0))
    throw Error("Rigid2dFitOptions: convergence_rad must be > 0, got " +
                std::to_string(convergence_rad));
  if (!pivot_in_src.allFinite()) throw Error("Rigid2dFitOptions: pivot_in_src must be finite");
}

Rigid2dFit FitRigid2d(const std::vector<Correspondence2d>& corr, const Rigid2dFitOptions& options) {
  options.Check();
  Rigid2dFit fit;
  fit.num_correspondences = static_cast<int>(corr.size());
  for (size_t i = 0; i < corr.size(); ++i) {
    if (!AllFinite(corr[i]))
      throw Error("FitRigid2d: correspondence " + std::to_string(i) + " is not finite");
    if (corr[i].weight < 0)
      throw Error("FitRigid2d: correspondence " + std::to_string(i) + ": negative weight");
    CheckPsd(corr[i].src_covariance, i, "src_covariance");
    CheckPsd(corr[i].dst_covariance, i, "dst_covariance");
  }
  if (corr.size() < 2) {
    fit.message = "too few correspondences: " + std::to_string(corr.size()) + " < 2";
    return fit;
  }

  // Closed form with scalar weights.
  std::vector<Eigen::Vector2d> src, dst;
  std::vector<double> w;
  src.reserve(corr.size());
  dst.reserve(corr.size());
  w.reserve(corr.size());
  for (const auto& c : corr) {
    src.push_back(c.src);
    dst.push_back(c.dst);
    w.push_back(ScalarWeight(c));
  }
  std::vector<Pose2> models;
  Rigid2dEstimator::Estimate(src, dst, &models, w);
  if (models.empty()) {
    fit.message = "degenerate: coincident source points or zero weights";
    return fit;
  }

  // Gauss-Newton on (m, yaw): dst = R (src - c) + m, c the pivot.
  const Eigen::Vector2d c = options.use_pivot ? options.pivot_in_src : Eigen::Vector2d::Zero();
  double yaw = models[0].yaw;
  Eigen::Vector2d m = models[0] * c;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  double chi2 = 0, sq = 0;
  auto accumulate = [&](Eigen::Vector3d* g) {
    h.setZero();
    g->setZero();
    chi2 = 0;
    sq = 0;
    const Eigen::Matrix2d r = Rotation(yaw);
    for (const auto& k : corr) {
      const Eigen::Vector2d rs = r * (k.src - c);
      const Eigen::Vector2d res = k.dst - rs - m;
      Eigen::Matrix<double, 2, 3> j;
      j.leftCols<2>() = -Eigen::Matrix2d::Identity();
      j.col(2) = -Perp(rs);
      const Eigen::Matrix2d info = Information(k, r);
      h += j.transpose() * info * j;
      *g += j.transpose() * info * res;
      chi2 += res.dot(info * res);
      sq += res.squaredNorm();
    }
  };
  Eigen::Vector3d g;
  int it = 0;
  for (; it < options.max_iterations; ++it) {
    accumulate(&g);
    const Eigen::Vector3d delta = -h.ldlt().solve(g);
    if (!delta.allFinite()) break;
    m += delta.head<2>();
    yaw = WrapAngle(yaw + delta(2));
    if (std::abs(delta(2)) < options.convergence_rad &&
        delta.head<2>().norm() < options.convergence_rad)
      break;
  }
  accumulate(&g);
  fit.num_iterations = it;

  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(h);
  const double emax = es.eigenvalues().maxCoeff(), emin = es.eigenvalues().minCoeff();
  if (!(emax > 0) || emin <= 1e-12 * emax) {
    fit.message = "singular information matrix (yaw or position unobservable)";
    return fit;
  }
  fit.covariance = h.inverse();
  fit.covariance = 0.5 * (fit.covariance + fit.covariance.transpose()).eval();
  const int dof = 2 * static_cast<int>(corr.size()) - 3;
  if (options.scale_covariance_by_residuals && dof > 0) {
    double s = chi2 / dof;
    if (options.only_inflate) s = std::max(1.0, s);
    fit.covariance *= s;
  }
  const Eigen::Vector2d t = m - Rotation(yaw) * c;
  fit.dst_from_src = Pose2(t.x(), t.y(), yaw);
  fit.chi2 = chi2;
  fit.rms_m = std::sqrt(sq / static_cast<double>(corr.size()));
  fit.success = true;
  return fit;
}

Eigen::Matrix3d ComposeCovarianceFixedRight(const Pose2& a_from_b,
                                            const Eigen::Matrix3d& a_from_b_covariance,
                                            const Pose2& b_from_c) {
  Eigen::Matrix3d j = Eigen::Matrix3d::Identity();
  j.block<2, 1>(0, 2) = Perp(a_from_b.rotation() * b_from_c.translation());
  return j * a_from_b_covariance * j.transpose();
}

}  // namespace alper::loc
