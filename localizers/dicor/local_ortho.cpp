#include "alper/localizers/dicor/local_ortho.h"

#include <cmath>

#include "alper/core/error.h"

namespace alper::dicor {

cv::Mat1b LocalOrtho::ValidMask() const {
  const cv::Mat1f& d = image.data;
  if (!valid.empty() && valid.size() != d.size())
    throw Error("LocalOrtho: valid mask is " + std::to_string(valid.cols) + "x" +
                std::to_string(valid.rows) + ", image is " + std::to_string(d.cols) + "x" +
                std::to_string(d.rows));
  cv::Mat1b out(d.size(), uchar(0));
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c)
      out(r, c) = (std::isfinite(d(r, c)) && (valid.empty() || valid(r, c) != 0)) ? 255 : 0;
  return out;
}

int LocalOrtho::CountValid() const { return cv::countNonZero(ValidMask()); }

}  // namespace alper::dicor
