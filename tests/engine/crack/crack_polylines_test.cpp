// Polylines from tile pieces: a crack cut by tile borders comes back as one polyline with its
// length and width; cracks are counted by connected skeletons; GeoJSON in both frames.
#include "engine/crack/crack_polylines.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/crack/crack_skeleton.h"

namespace soffit {
namespace {

// A skeleton canvas traced in tiles of `tile` pixels (with a 1-pixel look-around each side).
void TraceInTiles(const std::vector<uint8_t>& sk, int w, int h, int tile,
                  CrackPolylineCollector* out) {
  std::vector<float> width(w * h, 2.f);
  for (int ty = 0; ty < h; ty += tile) {
    for (int tx = 0; tx < w; tx += tile) {
      out->Add(TraceSkeleton(sk.data(), width.data(), w, h, w, 0, 0, tx, ty, std::min(w, tx + tile),
                             std::min(h, ty + tile)));
    }
  }
}

TEST(CrackPolylinesTest, ACrackCutByTilesIsOnePolyline) {
  const int w = 200, h = 100;
  std::vector<uint8_t> sk(w * h, 0);
  // A diagonal staircase from (10, 10) to (190, 70): slope 1/3.
  for (int x = 10; x <= 190; ++x) sk[(10 + (x - 10) / 3) * w + x] = 255;
  // A separate short crack.
  for (int y = 80; y < 95; ++y) sk[y * w + 30] = 255;
  CrackPolylineCollector c;
  TraceInTiles(sk, w, h, 32, &c);
  const CrackPolylineSet set = c.Finish(1.0, 0.0);
  EXPECT_EQ(set.crack_count, 2);
  ASSERT_EQ(set.polylines.size(), 2u);
  const CrackPolyline& longest =
      set.polylines[0].length_px > set.polylines[1].length_px ? set.polylines[0] : set.polylines[1];
  EXPECT_NEAR(longest.length_px, std::hypot(180.0, 60.0), 3.0);
  EXPECT_NEAR(longest.mean_width_px, 2.0, 1e-9);
  EXPECT_LE(longest.points.size(), 12u);  // simplified

  // GeoJSON in both frames.
  SurfaceFrame frame{0.5, 10.0, 2.0};
  const auto dir = std::filesystem::path(::testing::TempDir());
  ASSERT_TRUE(
      WriteCrackGeoJson(dir / "t_canvas.geojson", set, frame, GeoJsonCoordinates::kCanvasPixels)
          .ok());
  ASSERT_TRUE(
      WriteCrackGeoJson(dir / "t_surface.geojson", set, frame, GeoJsonCoordinates::kSurfaceMetres)
          .ok());
  std::ifstream a(dir / "t_canvas.geojson"), b(dir / "t_surface.geojson");
  const nlohmann::json ja = nlohmann::json::parse(a), jb = nlohmann::json::parse(b);
  EXPECT_EQ(ja["type"], "FeatureCollection");
  ASSERT_EQ(ja["features"].size(), 2u);
  const auto& pa = ja["features"][0]["geometry"]["coordinates"][0];
  const auto& pb = jb["features"][0]["geometry"]["coordinates"][0];
  EXPECT_NEAR(pb[0].get<double>(), 10.0 + pa[0].get<double>() * 0.5e-3, 1e-6);
  EXPECT_NEAR(pb[1].get<double>(), 2.0 + pa[1].get<double>() * 0.5e-3, 1e-6);
  EXPECT_NEAR(jb["features"][0]["properties"]["length_mm"].get<double>(),
              set.polylines[0].length_px * 0.5, 0.01);
  EXPECT_EQ(jb["soffit"]["coordinates"], "surface_m");
}

TEST(CrackPolylinesTest, SameCracksWhateverTheTileSize) {
  const int w = 150, h = 150;
  std::vector<uint8_t> sk(w * h, 0);
  for (int x = 5; x < 145; ++x) sk[(75 + static_cast<int>(20 * std::sin(x * 0.05))) * w + x] = 255;
  for (int y = 5; y < 70; ++y) sk[y * w + 60] = 255;  // a branch meeting nothing
  double length[3];
  int64_t cracks[3];
  int k = 0;
  for (int tile : {16, 50, 150}) {
    CrackPolylineCollector c;
    TraceInTiles(sk, w, h, tile, &c);
    const CrackPolylineSet set = c.Finish(1.0, 0.0);
    cracks[k] = set.crack_count;
    length[k] = 0;
    for (const auto& pl : set.polylines) length[k] += pl.length_px;
    ++k;
  }
  EXPECT_EQ(cracks[0], cracks[2]);
  EXPECT_EQ(cracks[1], cracks[2]);
  EXPECT_NEAR(length[0], length[2], 0.03 * length[2]);
  EXPECT_NEAR(length[1], length[2], 0.03 * length[2]);
}

}  // namespace
}  // namespace soffit
