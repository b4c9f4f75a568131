#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace alper {

// PNG I/O through OpenCV. A file that is missing, truncated (no IEND chunk) or
// of another depth or channel count than asked throws alper::Error naming it.
cv::Mat1b ReadPngGray8(const std::string& path);
cv::Mat1w ReadPngGray16(const std::string& path);
// Writes an 8- or 16-bit, 1- or 3-channel image atomically.
void WritePng(const std::string& path, const cv::Mat& image);

}  // namespace alper
