#include "tiles/z_order.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <vector>

namespace soffit {
namespace {

std::vector<int64_t> Visit(int64_t tiles_x, int64_t tiles_y) {
  ZOrder z(tiles_x, tiles_y);
  std::vector<int64_t> order;
  for (int64_t i = 0; i < tiles_x * tiles_y; ++i) order.push_back(z.Next());
  return order;
}

TEST(ZOrderTest, EveryTileExactlyOnce) {
  for (const auto& [w, h] : std::vector<std::pair<int64_t, int64_t>>{
           {1, 1}, {1, 7}, {7, 1}, {5, 3}, {16, 16}, {17, 33}, {100, 3}, {3, 100}}) {
    std::vector<int> seen(static_cast<size_t>(w * h), 0);
    for (const int64_t i : Visit(w, h)) {
      ASSERT_GE(i, 0);
      ASSERT_LT(i, w * h);
      ++seen[static_cast<size_t>(i)];
    }
    for (const int n : seen) EXPECT_EQ(n, 1) << w << "x" << h;
  }
}

TEST(ZOrderTest, SquareGridsFinishEachAlignedBlockBeforeTheNext) {
  // In a power-of-two grid every aligned 2^k block is visited as one run of 4^k tiles, which
  // is what lets the builder reduce each group as soon as it is produced.
  const int64_t n = 16;
  const std::vector<int64_t> order = Visit(n, n);
  for (int64_t side = 2; side <= n; side *= 2) {
    for (size_t start = 0; start < order.size(); start += static_cast<size_t>(side * side)) {
      const int64_t bx = order[start] % n / side, by = order[start] / n / side;
      for (size_t i = start; i < start + static_cast<size_t>(side * side); ++i) {
        EXPECT_EQ(order[i] % n / side, bx);
        EXPECT_EQ(order[i] / n / side, by);
      }
    }
  }
  EXPECT_EQ(order[0], 0);
  EXPECT_EQ(order[1], 1);
  EXPECT_EQ(order[2], n);
  EXPECT_EQ(order[3], n + 1);
}

TEST(ZOrderTest, AThinStripIsWalkedInSquareBlocks) {
  // 1000 x 3 tiles: blocks of 4 x 4, left to right, so no tile comes after one more than
  // two blocks to its right (a huge mostly empty square would jump across the strip).
  ZOrder z(1000, 3);
  EXPECT_EQ(z.block_side(), 4);
  const std::vector<int64_t> order = Visit(1000, 3);
  int64_t furthest = 0;
  for (const int64_t i : order) {
    const int64_t tx = i % 1000;
    EXPECT_GT(tx, furthest - 8);
    furthest = std::max(furthest, tx);
  }
}

}  // namespace
}  // namespace soffit
