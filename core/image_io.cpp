#include "alper/core/image_io.h"

#include <cstring>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "alper/core/error.h"
#include "alper/core/file_util.h"

namespace alper {
namespace {

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

// Checks the signature and that the file ends with an IEND chunk, which
// libpng would otherwise only notice (with a warning, after a partial decode)
// when the file is cut.
std::string ReadPngBytes(const std::string& path) {
  std::string bytes = ReadTextFile(path);
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kPngSignature, 8) != 0)
    throw Error(path + ": not a PNG file (bad signature)");
  static const char kIend[8] = {'I', 'E', 'N', 'D', '\xae', 'B', '`', '\x82'};
  if (bytes.size() < 8 + 25 + 12 || std::memcmp(bytes.data() + bytes.size() - 8, kIend, 8) != 0)
    throw Error(path + ": truncated PNG (no IEND chunk at the end)");
  return bytes;
}

cv::Mat Decode(const std::string& path) {
  const std::string bytes = ReadPngBytes(path);
  std::vector<unsigned char> buffer(bytes.begin(), bytes.end());
  cv::Mat image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  if (image.empty()) throw Error(path + ": cannot decode PNG (corrupt data)");
  return image;
}

std::string Describe(const cv::Mat& m) {
  const int bits = m.depth() == CV_8U ? 8 : m.depth() == CV_16U ? 16 : 0;
  return std::to_string(m.channels()) + " channel(s), " +
         (bits ? std::to_string(bits) + "-bit" : std::string("other depth"));
}

}  // namespace

cv::Mat1b ReadPngGray8(const std::string& path) {
  cv::Mat m = Decode(path);
  if (m.type() != CV_8UC1)
    throw Error(path + ": expected an 8-bit grey PNG, got " + Describe(m));
  return m;
}

cv::Mat1w ReadPngGray16(const std::string& path) {
  cv::Mat m = Decode(path);
  if (m.type() != CV_16UC1)
    throw Error(path + ": expected a 16-bit grey PNG, got " + Describe(m));
  return m;
}

void WritePng(const std::string& path, const cv::Mat& image) {
  if (image.empty()) throw Error(path + ": cannot write an empty image");
  if (image.depth() != CV_8U && image.depth() != CV_16U)
    throw Error(path + ": PNG needs an 8- or 16-bit image");
  std::vector<unsigned char> buffer;
  if (!cv::imencode(".png", image, buffer, {cv::IMWRITE_PNG_COMPRESSION, 3}))
    throw Error(path + ": PNG encoding failed");
  WriteFileAtomic(path, std::string(buffer.begin(), buffer.end()));
}

}  // namespace alper
