#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace alper {

// Float EXR I/O through OpenEXR (scanline files, ZIP compression on write).
// Errors (missing file, truncated or corrupt data, missing channel) throw
// alper::Error naming the file.

// Reads one channel as float32. With `channel` empty: the only channel of the
// file, else "Y", else "Z", else "R". A data window beyond kMaxExrSidePx a
// side or kMaxExrPixels is refused before any allocation.
cv::Mat1f ReadExr(const std::string& path, const std::string& channel = "");
constexpr int64_t kMaxExrSidePx = 100000;
constexpr int64_t kMaxExrPixels = 400000000;
// Names of the channels of an EXR file.
std::vector<std::string> ExrChannelNames(const std::string& path);

// Writes one or more same-sized float32 channels, atomically (temporary file
// then rename).
void WriteExr(const std::string& path, const std::vector<std::pair<std::string, cv::Mat1f>>& channels);
inline void WriteExr(const std::string& path, const cv::Mat1f& image,
                     const std::string& channel = "Y") {
  WriteExr(path, {{channel, image}});
}

}  // namespace alper
