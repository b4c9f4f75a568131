#include "alper/core/raster.h"

#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "alper/core/error.h"
#include "alper/core/rng.h"

namespace alper {
namespace {

Georef OrthoLike() { return {-40.0, 40.0, 0.25, 320, 320}; }

TEST(Georef, PixelCentreFollowsTheDesignFormula) {
  const Georef g = OrthoLike();
  const Eigen::Vector2d c = g.PixelToWorld(0, 0);
  EXPECT_DOUBLE_EQ(c.x(), -40.0 + 0.125);
  EXPECT_DOUBLE_EQ(c.y(), 40.0 - 0.125);
  const Eigen::Vector2d last = g.PixelToWorld(319, 319);
  EXPECT_DOUBLE_EQ(last.x(), 40.0 - 0.125);
  EXPECT_DOUBLE_EQ(last.y(), -40.0 + 0.125);
}

TEST(Georef, RoundTripWithin1e9Metres) {
  const Georef g{1234.5, -987.25, 0.25, 4000, 3000};
  Rng rng(3);
  for (int i = 0; i < 1000; ++i) {
    const double col = rng.Uniform(-10, 4010), row = rng.Uniform(-10, 3010);
    const Eigen::Vector2d w = g.PixelToWorld(col, row);
    const Eigen::Vector2d p = g.WorldToPixel(w.x(), w.y());
    const Eigen::Vector2d w2 = g.PixelToWorld(p.x(), p.y());
    EXPECT_LT((w2 - w).norm(), 1e-9);
    EXPECT_LT(std::abs(p.x() - col) * g.resolution_m, 1e-9);
    EXPECT_LT(std::abs(p.y() - row) * g.resolution_m, 1e-9);
  }
}

TEST(Georef, ContainsMatchesTheEdges) {
  const Georef g = OrthoLike();
  EXPECT_TRUE(g.Contains(-40.0, 40.0));
  EXPECT_FALSE(g.Contains(40.0, 0.0));
  EXPECT_FALSE(g.Contains(0.0, -40.0));
  EXPECT_TRUE(g.Contains(39.99, -39.99));
}

TEST(Georef, PhysicalRangesAreEnforced) {
  const Georef ok = OrthoLike();
  EXPECT_NO_THROW(ok.Validate("ortho.json"));
  auto message = [](Georef g) {
    try {
      g.Validate("ortho.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  Georef g = ok;
  g.x0 = 1e308;  // overflowed the mosaic's pixel indices
  EXPECT_NE(message(g).find("ortho.json: x0 and y0 must be within +-1e7 m"), std::string::npos) << message(g);
  g = ok;
  g.resolution_m = 1e-9;
  EXPECT_NE(message(g).find("resolution_m must be in [1e-4, 1e4] m"), std::string::npos) << message(g);
  g = ok;
  g.width = 200000;
  EXPECT_NE(message(g).find("width and height must be in [1, 100000] px"), std::string::npos) << message(g);
  g = ok;
  g.width = g.height = 50000;  // 2.5e9 pixels
  EXPECT_NE(message(g).find("at most 1e9 pixels"), std::string::npos) << message(g);
}

TEST(Georef, JsonRoundTripAndBadValues) {
  const Georef g = OrthoLike();
  EXPECT_TRUE(GeorefFromJson(GeorefToJson(g), "x.json") == g);
  nlohmann::json j = GeorefToJson(g);
  j["resolution_m"] = -1.0;
  EXPECT_THROW(GeorefFromJson(j, "x.json"), Error);
  j = GeorefToJson(g);
  j["width"] = "wide";
  try {
    GeorefFromJson(j, "ortho.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ortho.json: key 'width' must be an integer"),
              std::string::npos)
        << e.what();
  }
}

TEST(Raster, BilinearReproducesAPlaneExactly) {
  Raster r({0.0, 10.0, 0.5, 20, 20}, 0.f);
  for (int row = 0; row < 20; ++row)
    for (int col = 0; col < 20; ++col) {
      const Eigen::Vector2d w = r.georef.PixelToWorld(col, row);
      r.data(row, col) = static_cast<float>(2.0 * w.x() - 3.0 * w.y() + 1.0);
    }
  Rng rng(5);
  for (int i = 0; i < 200; ++i) {
    const double x = rng.Uniform(0.25, 9.75), y = rng.Uniform(0.25, 9.75);
    EXPECT_NEAR(r.SampleBilinear(x, y), 2.0 * x - 3.0 * y + 1.0, 1e-4);
  }
  EXPECT_TRUE(std::isnan(r.SampleBilinear(-1.0, 5.0)));
  EXPECT_TRUE(std::isnan(r.SampleBilinear(5.0, 11.0)));
}

TEST(Raster, NaNIsNoDataOnlyWhereItWeighs) {
  Raster r({0.0, 2.0, 1.0, 2, 2}, 1.f);
  r.data(0, 1) = NAN;
  // Exactly on the centre of a valid pixel: its neighbours have no weight.
  EXPECT_FLOAT_EQ(r.SampleBilinear(0.5, 1.5), 1.f);
  EXPECT_TRUE(std::isnan(r.SampleBilinear(1.0, 1.5)));
  EXPECT_FLOAT_EQ(r.SampleNearest(0.6, 0.6), 1.f);
  EXPECT_TRUE(std::isnan(r.SampleNearest(1.6, 1.6)));
}

}  // namespace
}  // namespace alper
