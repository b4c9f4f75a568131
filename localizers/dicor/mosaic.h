#pragma once

#include <cmath>

#include <deque>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/pose.h"
#include "alper/core/raster.h"
#include "alper/localizers/dicor/local_ortho.h"
#include "alper/localizers/dicor/preprocess.h"

namespace alper::dicor {

// One acquisition ready for mosaicking: its local orthoimage in L,
// pre-processed, with its footprint. Depends only on the images, so a
// factory computes it once per frame and shares it between runs.
struct PreparedFrame {
  int frame = -1;
  Georef georef_in_level;              // as LocalOrtho::image.georef
  cv::Mat1f image;                     // pre-processed, 0 where invalid
  cv::Mat1b valid;                     // 255 = valid
  int valid_count = 0;                 // px
  Eigen::Vector2d centroid_in_level = Eigen::Vector2d::Zero();  // m, footprint centroid
  cv::Rect valid_box;                  // px, bounding box of the valid pixels

  bool empty() const { return valid_count == 0; }
};

// Pre-processes one local orthoimage. `noise_sigma` is its noise std (DN).
PreparedFrame PrepareFrame(int frame, const LocalOrtho& ortho, const PreprocessOptions& options,
                           double noise_sigma);

// The acquisition buffer of paper section 3.3: the acquisitions of the last
// ~12 m driven, one kept every ~1.2 m of footprint motion.
struct BufferOptions {
  double min_footprint_shift_m = 1.2;  // m, keep a new acquisition when its footprint centroid
                                       // (placed by the input pose) moved this far from the last kept
  double max_driven_m = 12.0;          // m, drop entries acquired more than this distance ago
  double max_distance_m = 15.0;        // m, drop entries whose input position is farther than this
  int max_entries = 12;                // oldest dropped beyond this
  int min_entries = 6;                 // mosaic layers (with the current acquisition) before
                                       // an estimate is attempted

  std::string Check() const;  // empty when valid
};

struct BufferEntry {
  int frame = -1;
  Pose2 world_from_level;  // input pose at acquisition
  double distance_m = 0;   // driven distance at acquisition
  Eigen::Vector2d footprint_centroid_in_world = Eigen::Vector2d::Zero();
};

class AcquisitionBuffer {
 public:
  explicit AcquisitionBuffer(const BufferOptions& options);
  // Offers the current acquisition; returns true when it was kept. Drops
  // entries too far (in distance driven or in position) from it either way.
  bool Update(const PreparedFrame& frame, const Pose2& world_from_level, double distance_m);
  const std::deque<BufferEntry>& entries() const { return entries_; }

 private:
  BufferOptions options_;
  std::deque<BufferEntry> entries_;
};

// A placed layer: a prepared frame and the input pose that puts it in W.
struct MosaicLayer {
  const PreparedFrame* frame = nullptr;
  Pose2 world_from_level;
};

// The local orthomosaic on the orbital grid: same resolution, pixel (0, 0)
// on orbital pixel (col0, row0), both multiples of the alignment so that the
// coarse pyramid level coincides with the orbital one.
struct Mosaic {
  Georef georef;        // world frame
  int col0 = 0, row0 = 0;  // orbital pixel of mosaic pixel (0, 0)
  cv::Mat1f image;      // pre-processed values, 0 where invalid
  cv::Mat1b valid;      // 255 = valid
  cv::Mat1b layer;      // index of the layer shown (255: none)
  int valid_count = 0;

  bool empty() const { return valid_count == 0; }
};

// The bilinear value of `image` at (x, y) (pixel centres at integers) over
// its valid neighbours, the weights renormalised: false where they weigh
// less than 0.5. How mosaics and their turned coarse levels are resampled.
inline bool SampleValid(const cv::Mat1f& image, const cv::Mat1b& valid, double x, double y, float* out) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  double sw = 0, sv = 0;
  for (int k = 0; k < 4; ++k) {
    const int xx = x0 + (k & 1), yy = y0 + (k >> 1);
    if (xx < 0 || yy < 0 || xx >= image.cols || yy >= image.rows || !valid(yy, xx)) continue;
    const double wk = ((k & 1) ? fx : 1 - fx) * ((k >> 1) ? fy : 1 - fy);
    sw += wk;
    sv += wk * image(yy, xx);
  }
  if (sw < 0.5) return false;
  *out = static_cast<float>(sv / sw);
  return true;
}

// Builds the mosaic of `layers`, oldest first: a newer layer overwrites an
// older one wherever it is valid (the paper's "most recent on top"). Values
// are resampled bilinearly from the layers' grids (normalised over valid
// neighbours). `align_px` is the coarse pyramid factor.
Mosaic BuildMosaic(const std::vector<MosaicLayer>& layers, const Georef& orbital, int align_px);

}  // namespace alper::dicor
