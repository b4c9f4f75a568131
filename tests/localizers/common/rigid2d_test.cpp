#include "alper/localizers/common/rigid2d.h"

#include <cmath>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/rng.h"
#include "alper/localizers/common/uncertainty.h"

namespace alper::loc {
namespace {

std::vector<Eigen::Vector2d> Cloud(Rng& rng, int n, double extent) {
  std::vector<Eigen::Vector2d> p;
  for (int i = 0; i < n; ++i) p.push_back({rng.Uniform(-extent, extent), rng.Uniform(-extent, extent)});
  return p;
}

TEST(Rigid2dEstimator, RecoversAnExactTransform) {
  Rng rng(1);
  const Pose2 truth(12.5, -3.0, DegToRad(37.0));
  const auto src = Cloud(rng, 5, 10.0);
  std::vector<Eigen::Vector2d> dst;
  for (const auto& p : src) dst.push_back(truth * p);
  std::vector<Pose2> models;
  Rigid2dEstimator::Estimate(src, dst, &models);
  ASSERT_EQ(models.size(), 1u);
  // Closed form on exact data: rounding only.
  EXPECT_NEAR(models[0].x, truth.x, 1e-9);
  EXPECT_NEAR(models[0].y, truth.y, 1e-9);
  EXPECT_NEAR(models[0].yaw, truth.yaw, 1e-12);
  std::vector<double> res;
  Rigid2dEstimator::Residuals(src, dst, models[0], &res);
  for (double r : res) EXPECT_LT(r, 1e-18);
}

TEST(Rigid2dEstimator, MinimalSampleAndDegenerateInput) {
  const std::vector<Eigen::Vector2d> two_src = {{0, 0}, {1, 0}}, two_dst = {{5, 5}, {5, 6}};
  std::vector<Pose2> models;
  Rigid2dEstimator::Estimate(two_src, two_dst, &models);
  ASSERT_EQ(models.size(), 1u);  // kMinNumSamples = 2 fixes a rigid 2D transform
  EXPECT_NEAR(models[0].yaw, M_PI / 2, 1e-12);
  models.clear();
  const std::vector<Eigen::Vector2d> same = {{1, 1}, {1, 1}, {1, 1}};
  Rigid2dEstimator::Estimate(same, two_dst, &models);  // size mismatch
  EXPECT_TRUE(models.empty());
  Rigid2dEstimator::Estimate(same, same, &models);     // coincident: yaw unobservable
  EXPECT_TRUE(models.empty());
}

// The stated covariance must be the spread of the estimates: 4000 noisy
// fits, empirical vs predicted standard deviations within 6 % (the sampling
// error of a standard deviation from 4000 draws is ~1.1 %).
TEST(FitRigid2d, CovarianceMatchesMonteCarloSpread) {
  Rng rng(7);
  const Pose2 truth(-4.0, 20.0, DegToRad(-120.0));
  const auto src = Cloud(rng, 6, 8.0);
  const double s_src = 0.15, s_dst = 0.25;  // m, 1-sigma per axis
  Rigid2dFitOptions fo;
  fo.use_pivot = true;
  fo.pivot_in_src = {3.0, -2.0};  // e.g. the rover, off the centroid
  Eigen::Matrix3d predicted = Eigen::Matrix3d::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  const int trials = 4000;
  const Eigen::Vector2d pivot_truth = truth * fo.pivot_in_src;
  for (int t = 0; t < trials; ++t) {
    std::vector<Correspondence2d> c;
    for (const auto& p : src) {
      Correspondence2d k;
      k.src = p + s_src * Eigen::Vector2d(rng.Normal(), rng.Normal());
      k.dst = truth * p + s_dst * Eigen::Vector2d(rng.Normal(), rng.Normal());
      k.src_covariance = s_src * s_src * Eigen::Matrix2d::Identity();
      k.dst_covariance = s_dst * s_dst * Eigen::Matrix2d::Identity();
      c.push_back(k);
    }
    const Rigid2dFit fit = FitRigid2d(c, fo);
    ASSERT_TRUE(fit.success) << fit.message;
    const Eigen::Vector2d piv = fit.dst_from_src * fo.pivot_in_src;
    const Eigen::Vector3d e(piv.x() - pivot_truth.x(), piv.y() - pivot_truth.y(),
                            WrapAngle(fit.dst_from_src.yaw - truth.yaw));
    mean += e;
    second += e * e.transpose();
    predicted += fit.covariance;
  }
  mean /= trials;
  const Eigen::Matrix3d empirical = second / trials - mean * mean.transpose();
  predicted /= trials;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(std::sqrt(empirical(i, i)) / std::sqrt(predicted(i, i)), 1.0, 0.06) << "axis " << i;
    EXPECT_LT(std::abs(mean(i)), 4 * std::sqrt(predicted(i, i) / trials)) << "biased axis " << i;
  }
  // Correlation x-yaw is what the pivot changes: check its sign and size too
  // (absolute error of a correlation from 4000 draws ~ 0.016).
  const double rho_emp = empirical(0, 2) / std::sqrt(empirical(0, 0) * empirical(2, 2));
  const double rho_pred = predicted(0, 2) / std::sqrt(predicted(0, 0) * predicted(2, 2));
  EXPECT_NEAR(rho_emp, rho_pred, 0.06);
}

TEST(FitRigid2d, WeightsWithoutCovariancesAndFailures) {
  std::vector<Correspondence2d> c(3);
  c[0].src = {0, 0};
  c[1].src = {4, 0};
  c[2].src = {0, 3};
  const Pose2 truth(1, 2, 0.3);
  for (auto& k : c) k.dst = truth * k.src;
  c[2].dst += Eigen::Vector2d(1.0, 0);  // an outlier with a tiny weight
  c[2].weight = 1e-8;
  Rigid2dFit fit = FitRigid2d(c);
  ASSERT_TRUE(fit.success);
  EXPECT_NEAR(fit.dst_from_src.yaw, truth.yaw, 1e-6);  // the two heavy points decide
  EXPECT_EQ(fit.num_correspondences, 3);

  fit = FitRigid2d({c[0]});
  EXPECT_FALSE(fit.success);
  EXPECT_NE(fit.message.find("too few"), std::string::npos);
  std::vector<Correspondence2d> same(3, c[0]);
  fit = FitRigid2d(same);
  EXPECT_FALSE(fit.success);
  EXPECT_NE(fit.message.find("degenerate"), std::string::npos);

  c[0].src_covariance << 1, 0, 0, -1;  // not PSD: a contract violation
  EXPECT_THROW(FitRigid2d(c), Error);
  c[0].src_covariance << 1, 2, 2, 1;  // positive diagonal, eigenvalues 3 and -1
  try {
    FitRigid2d(c);
    ADD_FAILURE() << "accepted a covariance with eigenvalue -1";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("correspondence 0: src_covariance is not positive semi-definite (eigenvalue -1"),
              std::string::npos)
        << e.what();
  }
  c[0].src_covariance << 1, 0.999, 0.999, 1;  // eigenvalues 1.999 and 0.001
  EXPECT_TRUE(FitRigid2d(c).success);
  c[0].src_covariance.setZero();
  c[0].dst.x() = NAN;
  EXPECT_THROW(FitRigid2d(c), Error);
}

// ComposeCovarianceFixedRight against sampling: 20000 draws, 3 % on sigmas.
TEST(Uncertainty, ComposeAndPointCovariance) {
  Rng rng(3);
  const Pose2 a_from_b(10, 5, 0.8), b_from_c(6, -2, 0.4);
  Eigen::Matrix3d cov = Eigen::Vector3d(0.04, 0.09, 0.003).asDiagonal();
  const Eigen::Matrix3d pred = ComposeCovarianceFixedRight(a_from_b, cov, b_from_c);
  const Eigen::Matrix2d pred_pt = PointCovarianceInWorld(a_from_b, cov, b_from_c.translation(), Eigen::Matrix2d::Zero());
  Eigen::Matrix3d emp = Eigen::Matrix3d::Zero();
  const Pose2 ref = a_from_b * b_from_c;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const Pose2 p(a_from_b.x + 0.2 * rng.Normal(), a_from_b.y + 0.3 * rng.Normal(),
                  a_from_b.yaw + std::sqrt(0.003) * rng.Normal());
    const Pose2 q = p * b_from_c;
    const Eigen::Vector3d e(q.x - ref.x, q.y - ref.y, WrapAngle(q.yaw - ref.yaw));
    emp += e * e.transpose() / n;
  }
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::sqrt(emp(i, i) / pred(i, i)), 1.0, 0.03);
  EXPECT_NEAR(pred_pt(0, 0), pred(0, 0), 1e-12);  // the point is the composed translation
  EXPECT_NEAR(MaxSigma(Eigen::Vector2d(4.0, 9.0).asDiagonal()), 3.0, 1e-12);
}

TEST(Uncertainty, Chi2Quantiles) {
  EXPECT_NEAR(Chi2Quantile(2, 0.99), 9.2103, 1e-4);   // exact for 2 dof
  EXPECT_NEAR(Chi2Quantile(2, 0.5), 1.3863, 1e-4);
  EXPECT_NEAR(Chi2Quantile(3, 0.99), 11.345, 0.01 * 11.345);  // Wilson-Hilferty: < 1 %
  EXPECT_NEAR(Chi2Quantile(1, 0.95), 3.8415, 1e-3);  // exact for 1 dof (z^2)
  EXPECT_THROW(Chi2Quantile(0, 0.5), Error);
  EXPECT_THROW(Chi2Quantile(2, 1.0), Error);
}

}  // namespace
}  // namespace alper::loc
