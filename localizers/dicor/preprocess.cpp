#include "alper/localizers/dicor/preprocess.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::dicor {

std::string PreprocessOptions::Check() const {
  if (method != "none" && method != "highpass" && method != "wallis")
    return "preprocess.method must be none, highpass or wallis, got '" + method + "'";
  if (!(window_sigma_m > 0)) return "preprocess.window_sigma_m must be > 0";
  if (!(contrast_floor >= 0)) return "preprocess.contrast_floor must be >= 0";
  if (!(noise_floor >= 0)) return "preprocess.noise_floor must be >= 0";
  if (!(clip >= 0)) return "preprocess.clip must be >= 0";
  if (!(smooth_m >= 0)) return "preprocess.smooth_m must be >= 0";
  return "";
}

namespace {

cv::Mat1f Blur(const cv::Mat1f& in, double sigma_px) {
  cv::Mat1f r;
  cv::GaussianBlur(in, r, cv::Size(0, 0), sigma_px, sigma_px, cv::BORDER_CONSTANT);
  return r;
}

double StdOver(const cv::Mat1f& image, const cv::Mat1b& valid) {
  cv::Scalar mean, stddev;
  cv::meanStdDev(image, mean, stddev, valid);
  return stddev[0];
}

}  // namespace

cv::Mat1f Preprocess(const PreprocessOptions& o, const cv::Mat1f& image, const cv::Mat1b& valid_in,
                     double resolution_m, double noise_sigma) {
  if (const std::string e = o.Check(); !e.empty()) throw Error("Preprocess: " + e);
  if (!(resolution_m > 0)) throw Error("Preprocess: resolution_m must be > 0");
  cv::Mat1b valid = valid_in.empty() ? cv::Mat1b(image.size(), uchar(255)) : valid_in.clone();
  if (valid.size() != image.size()) throw Error("Preprocess: mask and image sizes differ");
  valid.setTo(0, image != image);  // NaN is no data
  cv::Mat1f out(image.size(), 0.f);
  if (cv::countNonZero(valid) == 0) return out;
  cv::Mat1f w;
  valid.convertTo(w, CV_32F, 1.0 / 255.0);
  cv::Mat1f img = image.clone();
  img.setTo(0.f, valid == 0);

  if (o.smooth_m > 0) {
    const double s = o.smooth_m / resolution_m;
    img = Blur(img, s) / cv::max(Blur(w, s), 1e-6f);
    img.setTo(0.f, valid == 0);
  }
  cv::Mat1f v;
  if (o.method == "none") {
    v = img - static_cast<float>(cv::mean(img, valid)[0]);
  } else {
    const double s = o.window_sigma_m / resolution_m;
    const cv::Mat1f den = cv::max(Blur(w, s), 1e-6f);
    const cv::Mat1f m1 = Blur(img, s) / den;  // img is 0 where invalid
    v = img - m1;
    if (o.method == "wallis") {
      cv::Mat1f m2 = Blur(img.mul(img), s) / den - m1.mul(m1);
      m2 = cv::max(m2, 0.f);
      cv::Mat1f local_std;
      cv::sqrt(m2, local_std);
      const double floor_std =
          std::max({o.contrast_floor * StdOver(v, valid), 1e-12, o.noise_floor * noise_sigma});
      v = v / cv::max(local_std, static_cast<float>(floor_std));
    }
  }
  // One global scale. "none", "highpass": an image of noise only is divided
  // by the noise floor. "wallis" is already in local stds (floored by the
  // noise), so it is only brought down to unit std when above.
  const double scale = o.method == "wallis"
                           ? std::max(StdOver(v, valid), 1.0)
                           : std::max({StdOver(v, valid), o.noise_floor * noise_sigma, 1e-12});
  v /= scale;
  const float c = static_cast<float>(o.clip);
  for (int r = 0; r < v.rows; ++r)
    for (int col = 0; col < v.cols; ++col) {
      if (!valid(r, col)) continue;
      const float x = v(r, col);
      out(r, col) = c > 0 ? c * std::tanh(x / c) : x;
    }
  return out;
}

}  // namespace alper::dicor
