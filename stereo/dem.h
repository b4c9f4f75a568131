#pragma once

#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "alper/core/pose.h"
#include "alper/core/raster.h"
#include "alper/stereo/cloud.h"
#include "alper/stereo/options.h"

namespace alper::stereo {

// A local DEM: statistics of the heights (z) of the points falling in each
// cell of a grid that is axis-aligned in its frame F ("L", "R" or "W"). The
// georef follows core's Georef in F: (x0, y0) is the corner at min x, max y;
// row 0 is the +y side; the centre of (col, row) is (x0 + (col+0.5)·res,
// y0 − (row+0.5)·res). No-data is NaN in every layer but `count`.
struct LocalDem {
  std::string frame;     // "L", "R" or "W"
  Georef georef;         // in `frame`
  cv::Mat1f mean;        // m, mean height of the cell's points (or filled, see `filled`)
  cv::Mat1f min, max;    // m, lowest / highest point of the cell
  cv::Mat1f spread;      // m, standard deviation of the heights (0 for one point)
  cv::Mat1f count;       // points in the cell (0 = no data)
  cv::Mat1b filled;      // 1 where `mean` was interpolated by hole filling (count = 0)

  bool empty() const { return mean.empty(); }
  // The mean height as a core Raster (shares the pixels).
  Raster Height() const;
  // Cells with a height (measured or filled).
  int ValidCells() const;
};

// The grid centre in F: the rover origin (frame_from_rover's translation)
// plus `center_distance_m` along the camera's viewing direction projected on
// the horizontal plane of F.
Eigen::Vector2d GridCenter(const Pose3& frame_from_camera, const Pose3& frame_from_rover,
                           double center_distance_m);

// A grid of size_x_m × size_y_m and cell `cell_m` around `center`, its
// corner snapped to a multiple of `snap_m` in F (the orbital resolution), so
// that the fine and coarse grids nest and W grids align with orbital pixels.
Georef MakeDemGrid(const Eigen::Vector2d& center, const DemOptions& options, double cell_m,
                   double snap_m);

// Bins the points of a cloud (in F) into the grid; a cell with fewer than
// `min_count` points is no-data.
LocalDem GridCloud(const PointCloud& cloud, const Georef& grid, int min_count,
                   const std::string& frame);

// Fills enclosed no-data holes (4-connected regions not touching the grid
// border) of at most `max_cells` cells by harmonic interpolation of `mean`
// from the surrounding cells; marks them in `filled`. Returns cells filled.
int FillSmallHoles(LocalDem* dem, int max_cells);

// Files: <base>.exr (channels mean, min, max, spread, count, filled) and
// <base>.json (georef, frame), each written atomically.
void WriteDem(const std::string& base, const LocalDem& dem);
LocalDem ReadDem(const std::string& base);

}  // namespace alper::stereo
