#include "alper/core/exr_io.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfThreading.h>
#include <Iex.h>

#include "alper/core/error.h"
#include "alper/core/file_util.h"

namespace alper {
namespace {

std::string PickChannel(const Imf::ChannelList& list, const std::string& path,
                        const std::string& wanted) {
  std::vector<std::string> names;
  for (auto it = list.begin(); it != list.end(); ++it) names.emplace_back(it.name());
  auto has = [&](const std::string& n) {
    return std::find(names.begin(), names.end(), n) != names.end();
  };
  if (!wanted.empty()) {
    if (has(wanted)) return wanted;
  } else {
    if (names.size() == 1) return names.front();
    for (const char* n : {"Y", "Z", "R"})
      if (has(n)) return n;
  }
  std::string all;
  for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
  throw Error(path + ": no channel '" + (wanted.empty() ? std::string("Y") : wanted) +
              "' (channels: " + (all.empty() ? "none" : all) + ")");
}

}  // namespace

std::vector<std::string> ExrChannelNames(const std::string& path) {
  RequireFile(path);
  try {
    Imf::InputFile file(path.c_str());
    std::vector<std::string> names;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it)
      names.emplace_back(it.name());
    return names;
  } catch (const std::exception& e) {
    throw Error(path + ": not a readable EXR file: " + e.what());
  }
}

cv::Mat1f ReadExr(const std::string& path, const std::string& channel) {
  RequireFile(path);
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int64_t w64 = int64_t(dw.max.x) - dw.min.x + 1, h64 = int64_t(dw.max.y) - dw.min.y + 1;
    if (w64 <= 0 || h64 <= 0) throw Error(path + ": empty EXR data window");
    // Bounded before anything is allocated: a header may claim any size.
    if (w64 > kMaxExrSidePx || h64 > kMaxExrSidePx || w64 * h64 > kMaxExrPixels)
      throw Error(path + ": EXR data window " + std::to_string(w64) + " x " + std::to_string(h64) +
                  " px, expected at most 100000 px a side and 4e8 pixels");
    const int width = static_cast<int>(w64), height = static_cast<int>(h64);
    const std::string name = PickChannel(file.header().channels(), path, channel);
    cv::Mat1f image(height, width);
    Imf::FrameBuffer fb;
    char* base = reinterpret_cast<char*>(image.ptr<float>(0)) -
                 (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * width) *
                     static_cast<ptrdiff_t>(sizeof(float));
    fb.insert(name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * width));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return image;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path + ": not a readable EXR file (truncated or corrupt?): " + e.what());
  }
}

void WriteExr(const std::string& path,
              const std::vector<std::pair<std::string, cv::Mat1f>>& channels) {
  if (channels.empty()) throw Error(path + ": WriteExr needs at least one channel");
  const int width = channels.front().second.cols, height = channels.front().second.rows;
  if (width <= 0 || height <= 0) throw Error(path + ": cannot write an empty image");
  std::vector<cv::Mat1f> continuous;
  for (const auto& [name, image] : channels) {
    if (image.cols != width || image.rows != height)
      throw Error(path + ": channel '" + name + "' is " + std::to_string(image.cols) + "x" +
                  std::to_string(image.rows) + ", expected " + std::to_string(width) + "x" +
                  std::to_string(height));
    continuous.push_back(image.isContinuous() ? image : image.clone());
  }
  const std::filesystem::path target(path);
  if (target.has_parent_path()) std::filesystem::create_directories(target.parent_path());
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + ".exr";
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::FrameBuffer fb;
    for (size_t i = 0; i < channels.size(); ++i) {
      header.channels().insert(channels[i].first, Imf::Channel(Imf::FLOAT));
      fb.insert(channels[i].first,
                Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(continuous[i].ptr<float>(0)),
                           sizeof(float), sizeof(float) * width));
    }
    {
      Imf::OutputFile file(tmp.c_str(), header);
      file.setFrameBuffer(fb);
      file.writePixels(height);
    }
  } catch (const std::exception& e) {
    std::filesystem::remove(tmp);
    throw Error(path + ": EXR write failed: " + e.what());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, target, ec);
  if (ec) throw Error(path + ": cannot replace: " + ec.message());
}

}  // namespace alper
