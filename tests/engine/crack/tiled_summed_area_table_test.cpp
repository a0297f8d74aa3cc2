// The tiled summed-area table equals a direct sum for random windows — windows crossing tile
// borders and sticking out past the canvas edges included — for any tile size, and stays
// correct when the cache is far too small to hold it (tiles spill and come back).
#include "engine/crack/tiled_summed_area_table.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <vector>

namespace soffit {
namespace {

std::unique_ptr<TileCache> Cache(int64_t budget) {
  TileCacheOptions o;
  o.budget_bytes = budget;
  o.store.scratch_dir = ::testing::TempDir();
  return std::move(TileCache::Create(o).value());
}

struct Grid {
  int64_t w, h;
  std::vector<double> v;
  double Sum(int64_t x0, int64_t y0, int64_t x1, int64_t y1) const {
    double s = 0;
    for (int64_t y = std::max<int64_t>(0, y0); y < std::min(h, y1); ++y) {
      for (int64_t x = std::max<int64_t>(0, x0); x < std::min(w, x1); ++x) s += v[y * w + x];
    }
    return s;
  }
  TiledSummedAreaTable::CellReader Reader() const {
    return [this](int64_t x, int64_t y, int cw, int ch, double* out) {
      for (int j = 0; j < ch; ++j) {
        for (int i = 0; i < cw; ++i) out[j * cw + i] = v[(y + j) * w + x + i];
      }
      return Status::Ok();
    };
  }
};

Grid RandomGrid(int64_t w, int64_t h, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(0, 9);
  Grid g{w, h, std::vector<double>(static_cast<size_t>(w * h))};
  for (double& x : g.v) x = d(rng) < 3 ? d(rng) : 0;  // sparse, like crack blocks
  return g;
}

class TiledSatTest : public ::testing::TestWithParam<int> {};

TEST_P(TiledSatTest, RandomWindowsEqualDirectSums) {
  const int tile = GetParam();
  const Grid g = RandomGrid(157, 93, 5);
  auto cache = Cache(64 << 20);
  auto sat = TiledSummedAreaTable::Build(cache.get(), g.w, g.h, tile, g.Reader());
  ASSERT_TRUE(sat.ok()) << sat.status().message();
  std::mt19937 rng(11);
  std::uniform_int_distribution<int64_t> x(-20, g.w + 20), y(-20, g.h + 20);
  for (int k = 0; k < 2000; ++k) {
    int64_t x0 = x(rng), x1 = x(rng), y0 = y(rng), y1 = y(rng);
    if (x0 > x1) std::swap(x0, x1);
    if (y0 > y1) std::swap(y0, y1);
    ASSERT_EQ((*sat)->WindowSum(x0, y0, x1, y1).value(), g.Sum(x0, y0, x1, y1))
        << "[" << x0 << "," << x1 << ") x [" << y0 << "," << y1 << ") tile " << tile;
  }
  // Windows that start or end exactly on tile borders, and the whole canvas.
  for (int64_t a = 0; a <= g.w; a += tile) {
    for (int64_t b = 0; b <= g.h; b += tile) {
      ASSERT_EQ((*sat)->WindowSum(a, b, g.w, g.h).value(), g.Sum(a, b, g.w, g.h));
      ASSERT_EQ((*sat)->WindowSum(0, 0, a, b).value(), g.Sum(0, 0, a, b));
      ASSERT_EQ((*sat)->WindowSum(a - 1, b - 1, a + 1, b + 1).value(),
                g.Sum(a - 1, b - 1, a + 1, b + 1));
    }
  }
  EXPECT_EQ((*sat)->PrefixSum(g.w, g.h).value(), g.Sum(0, 0, g.w, g.h));
}

INSTANTIATE_TEST_SUITE_P(TileSizes, TiledSatTest, ::testing::Values(1, 7, 16, 64, 200));

TEST(TiledSatSpillTest, CorrectWithACacheOfAFewTiles) {
  const Grid g = RandomGrid(300, 240, 9);
  const int tile = 16;
  const int64_t tile_bytes = (tile * tile + 2 * tile + 1) * 8;
  auto cache = Cache(4 * tile_bytes);  // 4 tiles of 300 resident at most
  auto sat = TiledSummedAreaTable::Build(cache.get(), g.w, g.h, tile, g.Reader());
  ASSERT_TRUE(sat.ok());
  EXPECT_GT(cache->stats().bytes_spilled, 0);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int64_t> x(0, g.w), y(0, g.h);
  for (int k = 0; k < 500; ++k) {
    int64_t x0 = x(rng), x1 = x(rng), y0 = y(rng), y1 = y(rng);
    if (x0 > x1) std::swap(x0, x1);
    if (y0 > y1) std::swap(y0, y1);
    ASSERT_EQ((*sat)->WindowSum(x0, y0, x1, y1).value(), g.Sum(x0, y0, x1, y1));
  }
  EXPECT_LE(cache->stats().peak_bytes, 4 * tile_bytes + 3 * tile_bytes);
}

TEST(TiledSatSpillTest, BatchedLookups) {
  const Grid g = RandomGrid(50, 40, 2);
  auto cache = Cache(8 << 20);
  auto sat = TiledSummedAreaTable::Build(cache.get(), g.w, g.h, 8, g.Reader());
  ASSERT_TRUE(sat.ok());
  const std::vector<int64_t> xs = {0, 3, 8, 17, 50, 60}, ys = {40, 0, 9, 16};
  std::vector<double> out(xs.size() * ys.size());
  ASSERT_TRUE((*sat)->PrefixSums(xs, ys, out.data()).ok());
  for (size_t j = 0; j < ys.size(); ++j) {
    for (size_t i = 0; i < xs.size(); ++i) {
      EXPECT_EQ(out[j * xs.size() + i], g.Sum(0, 0, xs[i], ys[j]));
    }
  }
}

}  // namespace
}  // namespace soffit
