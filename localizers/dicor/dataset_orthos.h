#pragma once

// Per-frame local orthoimages of a dataset for DICOR, from the stereo
// products (stereo/products.h): the stereo DEM in the level rover frame L
// and the left image, orthorectified at the orbital resolution, with a
// flat-ground fallback where the DEM has no height at all. They depend only
// on the images, so they are cached under DIR/derived/dicor/<key>-<inputs>/ (Dataset::InputsKey).

#include <string>
#include <vector>

#include "alper/core/dataset.h"
#include "alper/localizers/dicor/local_ortho.h"
#include "alper/stereo/options.h"

namespace alper::dicor {

struct OrthoSourceOptions {
  stereo::StereoOptions stereo;       // the stereo products used (cached by stereo/)
  bool flat_ground_fallback = true;   // DEM-grid cells without any height (beyond the stereo
                                      // range, textureless ground) get the frame's ground plane
  int min_plane_cells = 400;          // fine DEM cells needed to fit that plane; fewer: z_L = 0
  double plane_outlier_m = 0.15;      // m, cells this far above/below the first fit (rocks) are
                                      // left out of the second
  double max_plane_rms_m = 0.05;      // m, no fallback when the DEM departs from its plane by more
                                      // (r.m.s. of the second fit): the ground is not flat
  int threads = 0;                    // for stereo products still missing (0 = all cores)
  bool progress = true;               // progress bar on stderr while computing

  std::string Check() const;  // empty when valid
  // 12 hex digits naming the cache folder (stereo key, these options, version).
  std::string Key() const;
};

// Bumped whenever the orthoimages change for the same options.
constexpr const char* kDicorOrthoVersion = "dicor-ortho-1";

// The local orthoimage of one frame, computed (not cached); `seconds` gets
// the orthorectification time (stereo excluded).
LocalOrtho MakeDatasetOrtho(const Dataset& dataset, int frame, const OrthoSourceOptions& options,
                            double* seconds = nullptr);

// Every frame's orthoimage: read from DIR/derived/dicor/<key>-<inputs>/NNNNNN.{exr,json}
// when there, else computed (stereo products first, on `threads`) and written.
std::vector<LocalOrtho> LoadOrMakeDatasetOrthos(const Dataset& dataset,
                                                const OrthoSourceOptions& options);

std::string DicorCacheDir(const Dataset& dataset, const OrthoSourceOptions& options);

}  // namespace alper::dicor
