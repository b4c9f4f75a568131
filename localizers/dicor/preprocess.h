#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace alper::dicor {

// Radiometric pre-processing applied identically to the orbital orthoimage and
// to every local orthoimage before matching (docs/dicor.md, "Pre-processing").
// Every method ends with one global scale, so that the texture thresholds of
// the search are relative to the image's own contrast, and an image of pure
// noise (of known std) stays below them.
//
// - "none": the grey levels minus their mean, divided by
//   S = max(their std, noise_floor x noise std).
// - "highpass": minus the local mean over a Gaussian window (removes the
//   shading of the large-scale relief, exposure and vignetting gradients),
//   divided by S as above.
// - "wallis" (default): minus the local mean, divided by the local std
//   floored at max(contrast_floor x global std, noise_floor x noise std):
//   also equalises the texture strength, which the sun elevation changes
//   (strong shading at 20 degrees, albedo only at the zenith). Divided by
//   max(std, 1) so that it stays in local stds.
// `clip` > 0 then applies a soft clip c tanh(v / c) (in units of S), which
// bounds what cast shadows and sunlit rock faces, the features that move
// with the sun, can weigh in a ZNCC sum.
// Validity is respected (normalised convolution): no-data never leaks in.
struct PreprocessOptions {
  std::string method = "wallis";    // "none", "highpass", "wallis"
  double window_sigma_m = 2.0;      // m, Gaussian sigma of the local mean (and std)
  double contrast_floor = 0.25;     // "wallis": local stds below this x the global std are not
                                    // amplified (keeps flat areas flat)
  double noise_floor = 2.5;         // S >= this x the image noise std
  double clip = 0.0;                // units of S, soft-clip level; 0 = none
  double smooth_m = 0.0;            // m, Gaussian sigma applied first (0: none)

  // Empty when valid, else what is wrong.
  std::string Check() const;
};

// `image` float grey levels, `valid` 255 where usable (empty = all); returns
// the pre-processed image, 0 where invalid. `resolution_m` converts the
// windows to pixels; `noise_sigma` is the image's noise std in its own unit
// (0 if unknown).
cv::Mat1f Preprocess(const PreprocessOptions& options, const cv::Mat1f& image,
                     const cv::Mat1b& valid, double resolution_m, double noise_sigma);

}  // namespace alper::dicor
