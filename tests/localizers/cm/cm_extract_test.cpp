// `alper cm-extract` on the shared tiny dataset (rendered by the real
// generator): the picture and the blob table it announces, and a clear
// error for a frame the dataset does not have.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "alper/core/csv.h"
#include "alper/tests/core/test_dataset.h"

namespace alper {
namespace {

const std::string kTiny = std::string(ALPER_BINARY_DIR) + "/test-data/tiny";

using testing::RunAlper;

TEST(CmExtract, WritesThePictureAndTheBlobTable) {
  const std::string out = testing::FreshDir("cm_extract");
  std::string log;
  ASSERT_EQ(RunAlper("cm-extract " + kTiny + " --frame 1 --scale 2 --out " + out, &log), 0) << log;
  int blobs = -1, kept = -1, on_rock = -1, found = -1, visible = -1;
  const size_t at = log.find("frame 1: ");
  ASSERT_NE(at, std::string::npos) << log;
  ASSERT_EQ(std::sscanf(log.c_str() + at, "frame 1: %d blobs, %d kept, %d of them within 0.5 m of a catalogued rock; "
                                          "%d of %d catalogued rocks",
                        &blobs, &kept, &on_rock, &found, &visible),
            5)
      << log;
  EXPECT_LE(kept, blobs);
  EXPECT_LE(on_rock, kept);
  EXPECT_LE(found, visible);
  const cv::Mat img = cv::imread(out + "/frame_000001_extraction.png");
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.rows % 2, 0);  // DEM cells x --scale
  const CsvTable t = CsvTable::Read(out + "/frame_000001_blobs.csv");
  EXPECT_EQ(static_cast<int>(t.num_rows()), blobs);
  int kept_rows = 0, kept_on_rock_rows = 0;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    const bool row_kept = t.Cell(r, t.Column("verdict")) == "kept";
    kept_rows += row_kept;
    if (t.Cell(r, t.Column("nearest_rock_m")) == "nan") continue;
    // The nearest rock's size: a catalogued rock the extraction could see.
    EXPECT_GE(std::stod(t.Cell(r, t.Column("nearest_rock_diameter_m"))), 0.15) << "row " << r;
    EXPECT_GT(std::stod(t.Cell(r, t.Column("nearest_rock_height_m"))), 0) << "row " << r;
    kept_on_rock_rows += row_kept && std::stod(t.Cell(r, t.Column("nearest_rock_m"))) <= 0.5;
  }
  EXPECT_EQ(kept_rows, kept);
  EXPECT_EQ(kept_on_rock_rows, on_rock);

  EXPECT_NE(RunAlper("cm-extract " + kTiny + " --frame 999 --out " + out, &log), 0);
  EXPECT_NE(log.find("--frame 999 is not in 0.."), std::string::npos) << log;
}

}  // namespace
}  // namespace alper
