// The stereo products of the shared `tiny_dataset` fixture (rendered by the
// real generator with Blender: 160x128 px, 2 samples per pixel, so noisy
// images and a short depth range) against its ground-truth depth.
#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "alper/core/dataset.h"
#include "alper/stereo/evaluate.h"
#include "alper/stereo/products.h"

namespace alper::stereo {
namespace {

const std::string kTiny = std::string(ALPER_BINARY_DIR) + "/test-data/tiny";

TEST(TinyDataset, DisparityAndDemAgreeWithTheTrueDepth) {
  const Dataset d = Dataset::Open(kTiny);
  ASSERT_GE(d.frame_count(), 1);
  const StereoOptions options;
  long gt_valid = 0, returned = 0;
  double bad2_returned = 0, dh_sum = 0, cov_sum = 0;
  for (int f = 0; f < d.frame_count(); ++f) {
    const FrameProducts p = ComputeFrame(d, f, options);
    const cv::Mat1f depth = d.LoadDepth(f);
    const DisparityScore s = ScoreDisparity(p.disparity, DisparityFromDepth(depth, p.camera));
    gt_valid += s.gt_valid;
    returned += s.returned;
    bad2_returned += s.bad2_returned * s.returned;
    const LocalDem truth = TruthDem(depth, p.camera, p.level.frame_from_camera,
                                    p.level.dem.georef, "L", options.cloud, 1);
    const DemScore ds = ScoreDem(p.level.dem, truth);
    dh_sum += ds.median_abs_dh_m;
    cov_sum += ds.coverage;
    EXPECT_EQ(p.level.dem.frame, "L");
    EXPECT_GT(p.level.ortho_orbital.ValidCells(), 0) << "frame " << f;
  }
  const double density = double(returned) / gt_valid;
  const double bad2 = bad2_returned / returned;
  const double dh = dh_sum / d.frame_count(), coverage = cov_sum / d.frame_count();
  std::printf("tiny: density %.3f, bad-2px returned %.4f, DEM coverage %.3f, median |dh| %.4f m\n",
              density, bad2, coverage, dh);
  // Measured: density 0.95, bad-2px 5.8 %, coverage 0.63, median |dh| 2.8 cm
  // (at 160 px wide, σZ is 4x that of the 640 px bench). The bounds leave
  // about a factor 2 for the generator's changes of texture and noise, not
  // for a broken pipeline (density < 0.3, |dh| of decimetres).
  EXPECT_GT(density, 0.75);
  EXPECT_LT(bad2, 0.12);
  EXPECT_GT(coverage, 0.45);
  EXPECT_LT(dh, 0.05);
}

}  // namespace
}  // namespace alper::stereo
