// DICOR options: defaults valid, JSON round trip, errors that name the key.
#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/localizers/dicor/dicor_options_io.h"

namespace alper::dicor {
namespace {

TEST(DicorOptions, DefaultsAreValid) { EXPECT_EQ(DicorOptions().Check(), ""); }

TEST(DicorOptions, JsonRoundTrip) {
  DicorOptions o;
  o.preprocess.method = "highpass";
  o.buffer.min_entries = 3;
  o.search.sample_px = 10;
  o.analysis.max_sigma_m = 0.5;
  o.ortho.flat_ground_fallback = false;
  o.ortho.stereo.dem.cell_m = 0.05;
  o.window_margin_m = 1.5;
  const nlohmann::json j = DicorOptionsToJson(o);
  const DicorOptions back = DicorOptionsFromJson(j, "test");
  EXPECT_EQ(DicorOptionsToJson(back), j);
  EXPECT_EQ(back.preprocess.method, "highpass");
  EXPECT_EQ(back.buffer.min_entries, 3);
  EXPECT_FALSE(back.ortho.flat_ground_fallback);
}

TEST(DicorOptions, MissingKeysKeepTheirDefaults) {
  const DicorOptions o = DicorOptionsFromJson({{"search", {{"num_candidates", 3}}}}, "test");
  EXPECT_EQ(o.search.num_candidates, 3);
  EXPECT_EQ(o.search.sample_px, SearchOptions().sample_px);
}

TEST(DicorOptions, UnknownKeysAndBadValuesAreNamed) {
  try {
    DicorOptionsFromJson({{"search", {{"sample_size", 3}}}}, "C.json");
    FAIL() << "unknown key accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("search.sample_size"), std::string::npos) << e.what();
  }
  try {
    DicorOptionsFromJson({{"analysis", {{"lobe_level", 2.0}}}}, "C.json");
    FAIL() << "out-of-range value accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("lobe_level"), std::string::npos) << e.what();
  }
  EXPECT_THROW(DicorOptionsFromJson({{"window_sigmas", "wide"}}, "C.json"), Error);
}

}  // namespace
}  // namespace alper::dicor
