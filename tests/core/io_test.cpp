#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>

#include <gtest/gtest.h>

#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/exr_io.h"
#include "alper/core/file_util.h"
#include "alper/core/image_io.h"
#include "alper/core/json_io.h"
#include "alper/tests/core/test_dataset.h"

namespace alper {
namespace {

using alper::testing::FreshDir;

// Runs `f` and returns the alper::Error message it threw ("" if none).
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void Truncate(const std::string& path, double keep_fraction) {
  const auto size = std::filesystem::file_size(path);
  std::filesystem::resize_file(path, static_cast<uintmax_t>(size * keep_fraction));
}

bool BitEqual(const cv::Mat1f& a, const cv::Mat1f& b) {
  if (a.size() != b.size()) return false;
  for (int r = 0; r < a.rows; ++r)
    if (std::memcmp(a.ptr(r), b.ptr(r), sizeof(float) * a.cols) != 0) return false;
  return true;
}

TEST(Exr, RoundTripIsBitExactIncludingNaNAndExtremes) {
  const std::string dir = FreshDir("exr");
  cv::Mat1f img(37, 53);
  cv::randu(img, -1000.f, 1000.f);
  img(0, 0) = std::numeric_limits<float>::quiet_NaN();
  img(1, 1) = std::numeric_limits<float>::infinity();
  img(2, 2) = std::numeric_limits<float>::denorm_min();
  img(3, 3) = std::numeric_limits<float>::max();
  WriteExr(dir + "/a.exr", img);
  const cv::Mat1f back = ReadExr(dir + "/a.exr");
  EXPECT_TRUE(BitEqual(img, back));
  EXPECT_EQ(ExrChannelNames(dir + "/a.exr"), std::vector<std::string>{"Y"});
}

TEST(Exr, MultiChannelByName) {
  const std::string dir = FreshDir("exr");
  cv::Mat1f a(8, 9, 1.5f), b(8, 9, -2.f);
  WriteExr(dir + "/m.exr", {{"mean", a}, {"count", b}});
  EXPECT_TRUE(BitEqual(ReadExr(dir + "/m.exr", "count"), b));
  EXPECT_TRUE(BitEqual(ReadExr(dir + "/m.exr", "mean"), a));
  const std::string e = ErrorOf([&] { ReadExr(dir + "/m.exr", "height"); });
  EXPECT_NE(e.find("m.exr: no channel 'height' (channels: count, mean)"), std::string::npos) << e;
  EXPECT_NE(ErrorOf([&] { ReadExr(dir + "/m.exr"); }).find("no channel"), std::string::npos);
}

TEST(Exr, MissingAndTruncatedFilesNameTheFile) {
  const std::string dir = FreshDir("exr");
  EXPECT_EQ(ErrorOf([&] { ReadExr(dir + "/none.exr"); }), dir + "/none.exr: file not found");
  cv::Mat1f img(200, 300);
  cv::randu(img, 0.f, 1.f);
  WriteExr(dir + "/t.exr", img);
  Truncate(dir + "/t.exr", 0.5);
  const std::string e = ErrorOf([&] { ReadExr(dir + "/t.exr"); });
  EXPECT_EQ(e.rfind(dir + "/t.exr: not a readable EXR file", 0), 0u) << e;
  std::ofstream(dir + "/junk.exr") << "not an exr";
  EXPECT_EQ(ErrorOf([&] { ReadExr(dir + "/junk.exr"); }).rfind(dir + "/junk.exr: ", 0), 0u);
}

// A header may claim any data window: 50000 x 50000 floats (10 GB) are
// refused before anything is allocated.
TEST(Exr, AHugeDataWindowIsRefusedBeforeAllocation) {
  const std::string dir = FreshDir("exr");
  WriteExr(dir + "/h.exr", cv::Mat1f(4, 4, 1.f));
  std::string bytes;
  {
    std::ifstream in(dir + "/h.exr", std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  // dataWindow: name, type "box2i", size 16, then xMin yMin xMax yMax.
  const std::string key = std::string("dataWindow") + '\0' + "box2i" + '\0';
  const size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  const int32_t max_xy[2] = {49999, 49999};
  bytes.replace(at + key.size() + 4 + 8, 8, reinterpret_cast<const char*>(max_xy), 8);
  bytes += std::string(1 << 20, '\0');  // room for the line offsets the header now implies
  std::ofstream(dir + "/h.exr", std::ios::binary | std::ios::trunc) << bytes;
  const std::string e = ErrorOf([&] { ReadExr(dir + "/h.exr"); });
  EXPECT_NE(e.find("h.exr: EXR data window 50000 x 50000 px, expected at most 100000 px a side and 4e8 pixels"),
            std::string::npos)
      << e;
}

TEST(Png, RoundTripsAreBitExact) {
  const std::string dir = FreshDir("png");
  cv::Mat1b g8(48, 64);
  cv::Mat1w g16(30, 20);
  cv::randu(g8, 0, 256);
  cv::randu(g16, 0, 65536);
  WritePng(dir + "/a.png", g8);
  WritePng(dir + "/b.png", g16);
  EXPECT_EQ(cv::norm(ReadPngGray8(dir + "/a.png"), g8, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(ReadPngGray16(dir + "/b.png"), g16, cv::NORM_INF), 0.0);
  const std::string e = ErrorOf([&] { ReadPngGray16(dir + "/a.png"); });
  EXPECT_EQ(e, dir + "/a.png: expected a 16-bit grey PNG, got 1 channel(s), 8-bit");
}

TEST(Png, TruncatedOrForeignFilesAreRefusedWithTheirName) {
  const std::string dir = FreshDir("png");
  cv::Mat1b g8(100, 100);
  cv::randu(g8, 0, 256);
  WritePng(dir + "/a.png", g8);
  Truncate(dir + "/a.png", 0.6);
  EXPECT_EQ(ErrorOf([&] { ReadPngGray8(dir + "/a.png"); }),
            dir + "/a.png: truncated PNG (no IEND chunk at the end)");
  std::ofstream(dir + "/x.png") << "GIF89a....";
  EXPECT_EQ(ErrorOf([&] { ReadPngGray8(dir + "/x.png"); }),
            dir + "/x.png: not a PNG file (bad signature)");
}

TEST(Json, ParseErrorsAndWrongTypesNameFileAndKey) {
  const std::string dir = FreshDir("json");
  std::ofstream(dir + "/bad.json") << "{\"a\": 1,\n \"b\": }";
  const std::string e = ErrorOf([&] { LoadJsonFile(dir + "/bad.json"); });
  EXPECT_EQ(e.rfind(dir + "/bad.json: invalid JSON: parse error at line 2", 0), 0u) << e;
  const nlohmann::json j = {{"sun", {{"elevation_deg", "high"}}}};
  EXPECT_EQ(ErrorOf([&] { JsonGet<double>(j, "sun.elevation_deg", "ortho.json"); }),
            "ortho.json: key 'sun.elevation_deg' must be a number, got string (\"high\")");
  EXPECT_EQ(ErrorOf([&] { JsonGet<double>(j, "sun.azimuth_deg", "ortho.json"); }),
            "ortho.json: missing key 'sun.azimuth_deg'");
  EXPECT_DOUBLE_EQ(JsonGetOr<double>(j, "gain", "o.json", 2.5), 2.5);
}

// An integer outside the type it is read as is an error, never wrapped
// (calib width 4294967936 read as 640, runs_per_config 4294967297 as 1).
TEST(Json, IntegersOutOfTheirTypesRangeAreErrors) {
  const nlohmann::json j = nlohmann::json::parse(
      R"({"w": 4294967936, "runs": 4294967297, "neg": -1, "big": 18446744073709551615, "ok": 640})");
  EXPECT_EQ(ErrorOf([&] { JsonGet<int>(j, "w", "calib.json"); }),
            "calib.json: key 'w' = 4294967936 is out of range (-2147483648 to 2147483647)");
  EXPECT_NE(ErrorOf([&] { JsonGet<int>(j, "runs", "c.json"); }).find("out of range"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { JsonGet<unsigned>(j, "neg", "c.json"); }).find("out of range"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { JsonGet<long long>(j, "big", "c.json"); }).find("out of range"), std::string::npos);
  EXPECT_EQ(JsonGet<int>(j, "ok", "calib.json"), 640);
  EXPECT_EQ(JsonGet<long long>(j, "w", "calib.json"), 4294967936LL);
  EXPECT_EQ(JsonGet<std::uint64_t>(j, "big", "c.json"), 18446744073709551615ULL);
}

TEST(Csv, ColumnsCellsAndLinesInErrors) {
  const CsvTable t = CsvTable::Parse("id,x\n1,2.5\n2,abc\n", "rocks.csv");
  EXPECT_DOUBLE_EQ(t.GetDouble(0, t.Column("x")), 2.5);
  EXPECT_EQ(ErrorOf([&] { t.GetDouble(1, 1); }), "rocks.csv:3: column 'x': 'abc' is not a number");
  EXPECT_EQ(ErrorOf([&] { t.Column("y"); }), "rocks.csv: missing column 'y' (header: id,x)");
  EXPECT_EQ(ErrorOf([&] { t.RequireColumns({"id", "y"}); }),
            "rocks.csv:1: expected columns id,y, got id,x");
  EXPECT_EQ(ErrorOf([&] { CsvTable::Parse("a,b\n1\n", "p.csv"); }),
            "p.csv:2: 1 cells, expected 2 (one per column of the header)");
  EXPECT_EQ(ErrorOf([&] { CsvTable::Parse("", "e.csv"); }), "e.csv: empty CSV file (no header line)");
  EXPECT_EQ(ErrorOf([&] { t.GetInt(0, 1); }), "rocks.csv:2: column 'x': '2.5' is not an integer");
  // Decimal only, but for the non-finite values CsvWriter writes.
  const CsvTable h = CsvTable::Parse("x\n0x1p3\nnan\n-inf\n1e-3\n", "h.csv");
  EXPECT_EQ(ErrorOf([&] { h.GetDouble(0, 0); }), "h.csv:2: column 'x': '0x1p3' is not a number");
  EXPECT_TRUE(std::isnan(h.GetDouble(1, 0)));
  EXPECT_EQ(h.GetDouble(2, 0), -INFINITY);
  EXPECT_DOUBLE_EQ(h.GetDouble(3, 0), 1e-3);
}

TEST(Csv, WriterQuotesAndTheReaderDropsACutLastLine) {
  const std::string dir = FreshDir("csv");
  {
    CsvWriter w(dir + "/runs.csv", {"run_id", "reason"});
    w.WriteRow({"0", "too few rocks, 2 < 3"});
    w.WriteRow({"1", "say \"no\""});
  }
  {
    CsvWriter w(dir + "/runs.csv", {"run_id", "reason"}, /*append=*/true);
    w.WriteRow({"2", "ok"});
  }
  std::ofstream(dir + "/runs.csv", std::ios::app) << "3,cut wri";  // killed mid-line
  const CsvTable t = CsvTable::Read(dir + "/runs.csv", /*drop_incomplete_last_line=*/true);
  ASSERT_EQ(t.num_rows(), 3u);
  EXPECT_TRUE(t.dropped_last_line());
  EXPECT_EQ(t.Cell(0, 1), "too few rocks, 2 < 3");
  EXPECT_EQ(t.Cell(1, 1), "say \"no\"");
  EXPECT_EQ(t.GetInt(2, 0), 2);
  EXPECT_EQ(CsvWriter::Format(0.1), "0.1");
  EXPECT_EQ(std::stod(CsvWriter::Format(1.0 / 3.0)), 1.0 / 3.0);
}

TEST(FileUtil, AtomicWriteLeavesNoTemporaryAndReplaces) {
  const std::string dir = FreshDir("atomic");
  WriteFileAtomic(dir + "/a/b.txt", "one");
  WriteFileAtomic(dir + "/a/b.txt", "two");
  EXPECT_EQ(ReadTextFile(dir + "/a/b.txt"), "two");
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/a")) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

}  // namespace
}  // namespace alper
