#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"
#include "alper/core/raster.h"
#include "alper/stereo/dem.h"

namespace alper::stereo {

// A local orthoimage: the left image seen from above on the grid of a DEM.
struct Orthoimage {
  std::string frame;    // "L", "R" or "W", as the DEM's
  Georef georef;        // the DEM's grid
  cv::Mat1f intensity;  // grey level of the left image (0..255), NaN where invalid
  cv::Mat1b valid;      // 255 where `intensity` is valid, else 0

  bool empty() const { return intensity.empty(); }
  int ValidCells() const { return cv::countNonZero(valid); }
};

// Projects the centre of each cell, at the DEM's mean height, into the left
// image and samples it bilinearly. A cell without a fine height uses the
// coarse DEM's height of the coarse cell it lies in (`coarse` may be null).
// A cell is invalid when it has no height, projects outside the image or
// nearer than min_depth_m, or is hidden: the disparity at its pixel says the
// camera sees something nearer than the cell by more than 3 σZ + 2 cells.
Orthoimage RenderOrtho(const LocalDem& dem, const LocalDem* coarse, const cv::Mat1b& left,
                       const cv::Mat1f& disparity, const CameraModel& camera,
                       const Pose3& frame_from_camera, const CloudOptions& cloud_options);

// Block mean of `factor` × `factor` fine cells (the orbital resolution); a
// coarse cell is valid when at least `min_valid_fraction` of its cells are.
Orthoimage DownsampleOrtho(const Orthoimage& fine, int factor, double min_valid_fraction);

// Files: <base>.exr (channels intensity, valid as 0/1) and <base>.json (georef, frame).
void WriteOrtho(const std::string& base, const Orthoimage& ortho);
Orthoimage ReadOrtho(const std::string& base);

}  // namespace alper::stereo
