// Pre-processing: what it must remove (gain, offset, illumination gradients)
// and what it must keep (no-data stays out, noise stays below the texture
// thresholds).
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "alper/core/rng.h"
#include "alper/localizers/dicor/preprocess.h"
#include "alper/localizers/dicor/zncc_search.h"

namespace alper::dicor {
namespace {

// A textured 0.25 m image: blobs at several scales, grey levels ~ 100 +- 20.
cv::Mat1f Texture(int n, uint64_t seed) {
  Rng rng(seed);
  cv::Mat1f sum(n, n, 0.f);
  for (int scale : {2, 6, 16}) {
    cv::Mat1f g(n / scale + 4, n / scale + 4);
    for (auto& v : g) v = static_cast<float>(rng.Normal());
    cv::Mat1f big;
    cv::resize(g, big, cv::Size(g.cols * scale, g.rows * scale), 0, 0, cv::INTER_CUBIC);
    sum += big(cv::Rect(scale, scale, n, n));
  }
  return 100.f + 8.f * sum;
}

double MaxAbsDiff(const cv::Mat1f& a, const cv::Mat1f& b) { return cv::norm(a, b, cv::NORM_INF); }

double Correlation(const cv::Mat1f& a, const cv::Mat1f& b) {
  cv::Mat1f r;
  cv::matchTemplate(a, b, r, cv::TM_CCOEFF_NORMED);
  return r(0, 0);
}

TEST(DicorPreprocess, DefaultsAreValid) { EXPECT_EQ(PreprocessOptions().Check(), ""); }

TEST(DicorPreprocess, CheckNamesTheBadMember) {
  PreprocessOptions o;
  o.method = "clahe";
  EXPECT_NE(o.Check().find("preprocess.method"), std::string::npos);
  o = PreprocessOptions();
  o.window_sigma_m = 0;
  EXPECT_NE(o.Check().find("window_sigma_m"), std::string::npos);
}

TEST(DicorPreprocess, GainAndOffsetDoNotChangeTheResult) {
  const cv::Mat1f img = Texture(96, 1);
  for (const char* method : {"none", "highpass", "wallis"}) {
    PreprocessOptions o;
    o.method = method;
    const cv::Mat1f a = Preprocess(o, img, cv::Mat1b(), 0.25, 0.0);
    const cv::Mat1f b = Preprocess(o, 2.5f * img + 40.f, cv::Mat1b(), 0.25, 0.0);
    // float32 rounding: grey levels up to ~300 lose ~2e-5 each, and the local
    // mean subtraction cancels them into values of unit std; 1e-3 is still
    // far below anything a ZNCC of 64 pixels can see.
    EXPECT_LT(MaxAbsDiff(a, b), 1e-3) << method;
  }
}

TEST(DicorPreprocess, IlluminationGradientIsRemoved) {
  // A 40 DN ramp over 24 m (the shading of a gentle slope, a vignetting
  // gradient) on top of a texture of std ~ 14 DN.
  const cv::Mat1f img = Texture(96, 2);
  cv::Mat1f ramp = img.clone();
  for (int r = 0; r < ramp.rows; ++r)
    for (int c = 0; c < ramp.cols; ++c) ramp(r, c) += 40.f * c / ramp.cols;
  PreprocessOptions none;
  none.method = "none";
  const double raw = Correlation(Preprocess(none, img, {}, 0.25, 0), Preprocess(none, ramp, {}, 0.25, 0));
  for (const char* method : {"highpass", "wallis"}) {
    PreprocessOptions o;
    o.method = method;
    const double c = Correlation(Preprocess(o, img, {}, 0.25, 0), Preprocess(o, ramp, {}, 0.25, 0));
    // The local mean (sigma 2 m = 8 px) follows a linear ramp exactly away
    // from the borders; 0.97 leaves room for the borders.
    EXPECT_GT(c, 0.97) << method;
    EXPECT_GT(c, raw + 0.05) << method << ": no better than the raw image (" << raw << ")";
  }
}

TEST(DicorPreprocess, NoDataNeverLeaksIn) {
  const cv::Mat1f img = Texture(64, 3);
  cv::Mat1b valid(img.size(), uchar(255));
  cv::circle(valid, {20, 30}, 12, cv::Scalar(0), -1);
  cv::Mat1f poisoned = img.clone();
  poisoned.setTo(1e6f, valid == 0);
  poisoned(30, 20) = std::numeric_limits<float>::quiet_NaN();
  PreprocessOptions o;
  const cv::Mat1f a = Preprocess(o, img, valid, 0.25, 0);
  const cv::Mat1f b = Preprocess(o, poisoned, valid, 0.25, 0);
  EXPECT_LT(MaxAbsDiff(a, b), 1e-5);
  EXPECT_EQ(cv::countNonZero((a != 0) & (valid == 0)), 0) << "invalid pixels must read 0";
}

TEST(DicorPreprocess, PureNoiseStaysBelowTheOrbitalTextureThreshold) {
  // An orbital patch of noise only (sigma known from ortho.json) must read as
  // textureless, whatever the method.
  Rng rng(4);
  cv::Mat1f noise(80, 80);
  for (auto& v : noise) v = static_cast<float>(5000 + rng.Normal(0, 60));
  for (const char* method : {"none", "highpass", "wallis"}) {
    PreprocessOptions o;
    o.method = method;
    const cv::Mat1f p = Preprocess(o, noise, {}, 0.25, 60.0);
    cv::Scalar mean, sd;
    cv::meanStdDev(p, mean, sd);
    EXPECT_LT(sd[0], SearchOptions().min_orbital_std) << method;
  }
}

}  // namespace
}  // namespace alper::dicor
