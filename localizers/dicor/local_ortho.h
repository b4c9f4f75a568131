#pragma once

#include <opencv2/core.hpp>

#include "alper/core/raster.h"

namespace alper::dicor {

// A local orthoimage of one acquisition in the level rover frame L (see
// docs/architecture.md): a north-up style raster whose georef is read in L
// coordinates, i.e. PixelToWorld(col, row) gives (x_L forward, y_L left).
// Column index grows with x_L, row index grows towards -y_L (the rover's right).
// Values are grey levels (any unit: the pre-processing normalises them); NaN or
// valid == 0 is no data.
struct LocalOrtho {
  Raster image;     // in L; NaN = no data
  cv::Mat1b valid;  // same size as image.data, 255 = valid; empty = every non-NaN pixel

  bool empty() const { return image.data.empty(); }
  // Valid where image is finite and (valid empty or valid != 0).
  cv::Mat1b ValidMask() const;
  int CountValid() const;
};

}  // namespace alper::dicor
