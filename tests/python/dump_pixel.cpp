// Prints what the C++ reader makes of a dataset, for the Python reader's test
// to compare against (tests/python/test_reader.py).
//   dump_pixel DIR QUERY...
// One output line per query:
//   depth:FRAME:ROW:COL   depth of the frame's left camera at (row, col)
//   ortho:COL:ROW         world x y of that orthoimage pixel (fractions allowed)
//   dtm:X:Y               bilinear and nearest DTM height at world (x, y)
//   info                  name, frame count, rock count
// Numbers are printed with every digit (%.17g for doubles, %.9g for floats).
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "alper/core/dataset.h"
#include "alper/core/raster.h"

namespace {

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> parts;
  std::stringstream ss(s);
  std::string p;
  while (std::getline(ss, p, ':')) parts.push_back(p);
  return parts;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s DIR QUERY... (depth:FRAME:ROW:COL, ortho:COL:ROW, dtm:X:Y, info)\n",
                 argv[0]);
    return 2;
  }
  try {
    const alper::Dataset ds = alper::Dataset::Open(argv[1]);
    const alper::Raster dtm = ds.LoadDtm();
    for (int i = 2; i < argc; ++i) {
      const std::vector<std::string> q = Split(argv[i]);
      if (q.size() == 4 && q[0] == "depth") {
        const cv::Mat1f depth = ds.LoadDepth(std::stoi(q[1]));
        std::printf("%.9g\n", depth(std::stoi(q[2]), std::stoi(q[3])));
      } else if (q.size() == 3 && q[0] == "ortho") {
        const Eigen::Vector2d w = ds.ortho_info().georef.PixelToWorld(std::stod(q[1]), std::stod(q[2]));
        std::printf("%.17g %.17g\n", w.x(), w.y());
      } else if (q.size() == 3 && q[0] == "dtm") {
        const double x = std::stod(q[1]), y = std::stod(q[2]);
        std::printf("%.9g %.9g\n", dtm.SampleBilinear(x, y), dtm.SampleNearest(x, y));
      } else if (q.size() == 1 && q[0] == "info") {
        std::printf("%s %d %zu\n", ds.name().c_str(), ds.frame_count(), ds.rocks().size());
      } else {
        std::fprintf(stderr, "dump_pixel: unknown query '%s'\n", argv[i]);
        return 2;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dump_pixel: %s\n", e.what());
    return 1;
  }
  return 0;
}
