// Per-segment statistics: blocks by the segment of their centre, length split exactly at the
// segment boundaries, cracks by their centroid, totals that add up.
#include "engine/crack/crack_region_stats.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace soffit {
namespace {

TEST(CrackRegionStatsTest, SplitsLengthAndCountsAtSegmentBoundaries) {
  TileCacheOptions co;
  co.store.scratch_dir = ::testing::TempDir();
  auto cache = std::move(TileCache::Create(co).value());
  // 0.5 mm/px, 10-px blocks: 200 blocks = 2000 px = 1 m across, segments of 0.25 m (500 px,
  // 50 blocks each). Crack blocks: the first 10 of every block row in segment 0.
  const int64_t bw = 200, bh = 4;
  auto crack = TiledSummedAreaTable::Build(cache.get(), bw, bh, 16,
                                           [](int64_t x, int64_t y, int w, int h, double* out) {
                                             for (int j = 0; j < h; ++j) {
                                               for (int i = 0; i < w; ++i) {
                                                 out[j * w + i] = x + i < 10 ? 1 : 0;
                                               }
                                             }
                                             return Status::Ok();
                                           });
  auto valid = TiledSummedAreaTable::Build(cache.get(), bw, bh, 16,
                                           [](int64_t, int64_t, int w, int h, double* out) {
                                             std::fill(out, out + w * h, 1.0);
                                             return Status::Ok();
                                           });
  ASSERT_TRUE(crack.ok() && valid.ok());
  CrackPolylineSet set;
  CrackPolyline a;  // 100 px to 900 px along x: 0.4 m, crossing the boundary at 500 px
  a.crack = 0;
  a.points = {{100, 10}, {900, 10}};
  a.length_px = 800;
  a.mean_width_px = 2;
  CrackPolyline b;  // in segment 3 only
  b.crack = 1;
  b.points = {{1600, 20}, {1700, 20}};
  b.length_px = 100;
  b.mean_width_px = 4;
  set.polylines = {a, b};
  set.crack_count = 2;
  const SurfaceFrame frame{0.5, 0.0, 0.0};
  const CrackRegionStats s =
      ComputeRegionStats(2000, 10, frame, 0.25, **crack, **valid, set, {0.1, 0.2, 0.0, 0.05});
  ASSERT_EQ(s.segments.size(), 4u);
  EXPECT_NEAR(s.segments[0].crack_length_m, 0.2, 1e-9);  // 100..500 px
  EXPECT_NEAR(s.segments[1].crack_length_m, 0.2, 1e-9);  // 500..900 px
  EXPECT_NEAR(s.segments[2].crack_length_m, 0.0, 1e-9);
  EXPECT_NEAR(s.segments[3].crack_length_m, 0.05, 1e-9);
  EXPECT_EQ(s.segments[0].crack_blocks, 40);
  EXPECT_EQ(s.segments[1].crack_blocks, 0);
  EXPECT_EQ(s.segments[0].valid_blocks, 200);
  EXPECT_NEAR(s.segments[0].area_m2, 200 * 0.005 * 0.005, 1e-12);
  // Crack a's centroid is at 500 px, the first pixel of segment 1.
  EXPECT_EQ(s.segments[0].cracks, 0);
  EXPECT_EQ(s.segments[1].cracks, 1);
  EXPECT_EQ(s.segments[3].cracks, 1);
  EXPECT_NEAR(s.segments[3].mean_width_mm(), 2.0, 1e-9);
  EXPECT_NEAR(s.total.crack_length_m, 0.45, 1e-9);
  EXPECT_EQ(s.total.crack_blocks, 40);
  EXPECT_EQ(s.total.cracks, 2);
  EXPECT_DOUBLE_EQ(s.total.max_density, 0.2);
  EXPECT_NEAR(s.total.cracks_per_m2(), 2 / (800 * 0.005 * 0.005), 1e-9);

  const auto dir = std::filesystem::path(::testing::TempDir());
  ASSERT_TRUE(WriteRegionStatsCsv(dir / "stats.csv", s).ok());
  ASSERT_TRUE(WriteRegionStatsJson(dir / "stats.json", s, {{"input", "x"}}).ok());
  std::ifstream f(dir / "stats.csv");
  std::stringstream text;
  text << f.rdbuf();
  const std::string csv = text.str();
  EXPECT_NE(csv.find("total,"), std::string::npos);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 6);  // header, 4 segments, total
}

}  // namespace
}  // namespace soffit
