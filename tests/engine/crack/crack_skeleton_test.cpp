// Thinning and tracing: a thick stroke thins to a one-pixel line, a T traces into three pieces
// meeting at a junction, a loop is one closed piece, and pieces end "open" at the core edge.
#include "engine/crack/crack_skeleton.h"

#include <gtest/gtest.h>

#include <vector>

namespace soffit {
namespace {

std::vector<uint8_t> Canvas(int w, int h) { return std::vector<uint8_t>(w * h, 0); }

TEST(CrackSkeletonTest, ThickBarThinsToALine) {
  const int w = 60, h = 20;
  std::vector<uint8_t> m = Canvas(w, h);
  for (int y = 8; y <= 12; ++y) {
    for (int x = 5; x < 55; ++x) m[y * w + x] = 255;
  }
  ThinZhangSuen(m.data(), w, h, w);
  // Every column of the bar's middle holds exactly one skeleton pixel, on the middle row.
  for (int x = 10; x < 50; ++x) {
    int n = 0;
    for (int y = 0; y < h; ++y) n += m[y * w + x] != 0;
    EXPECT_EQ(n, 1) << x;
    EXPECT_EQ(m[10 * w + x], 255) << x;
  }
}

TEST(CrackSkeletonTest, TraceATJunction) {
  const int w = 40, h = 40;
  std::vector<uint8_t> m = Canvas(w, h);
  for (int x = 5; x <= 35; ++x) m[10 * w + x] = 255;   // the bar
  for (int y = 11; y <= 30; ++y) m[y * w + 20] = 255;  // the stem
  const std::vector<SkeletonPiece> pieces =
      TraceSkeleton(m.data(), nullptr, w, h, w, 100, 200, 0, 0, w, h);
  // Three pieces from the junction: left arm, right arm, stem (however the junction pixels
  // are shared out), and together they hold every skeleton pixel.
  ASSERT_GE(pieces.size(), 3u);
  size_t pixels = 0;
  for (const SkeletonPiece& p : pieces) {
    pixels += p.pixels.size();
    EXPECT_FALSE(p.open_front || p.open_back);
    for (const auto& q : p.pixels) {
      EXPECT_GE(q[0], 100);
      EXPECT_GE(q[1], 200);
    }
  }
  EXPECT_GE(pixels, 31u + 20u);
}

TEST(CrackSkeletonTest, LoopIsOneClosedPiece) {
  const int w = 30, h = 30;
  std::vector<uint8_t> m = Canvas(w, h);
  for (int i = 5; i <= 20; ++i) {
    m[5 * w + i] = m[20 * w + i] = m[i * w + 5] = m[i * w + 20] = 255;
  }
  const std::vector<SkeletonPiece> pieces =
      TraceSkeleton(m.data(), nullptr, w, h, w, 0, 0, 0, 0, w, h);
  // The corners have crossing number 2, so the square is node-free: one closed piece.
  ASSERT_EQ(pieces.size(), 1u);
  EXPECT_TRUE(pieces[0].closed);
  EXPECT_EQ(pieces[0].pixels.size(), 60u);
}

TEST(CrackSkeletonTest, PiecesEndOpenAtTheCoreEdge) {
  const int w = 50, h = 10;
  std::vector<uint8_t> m = Canvas(w, h);
  for (int x = 0; x < w; ++x) m[5 * w + x] = 255;
  std::vector<float> width(w * h, 3.f);
  // Core: columns 10..39 of the window.
  const std::vector<SkeletonPiece> pieces =
      TraceSkeleton(m.data(), width.data(), w, h, w, 0, 0, 10, 0, 40, h);
  ASSERT_EQ(pieces.size(), 1u);
  EXPECT_TRUE(pieces[0].open_front);
  EXPECT_TRUE(pieces[0].open_back);
  EXPECT_EQ(pieces[0].pixels.size(), 30u);
  EXPECT_DOUBLE_EQ(pieces[0].width_sum, 90.0);
}

TEST(CrackSkeletonTest, StaircaseNextToAnOpenEndMakesNoFalseLoop) {
  // The pattern thinning leaves on a diagonal just inside a core edge (column 10 here).
  const int w = 30, h = 10;
  std::vector<uint8_t> m = Canvas(w, h);
  for (int x = 4; x <= 9; ++x) m[7 * w + x] = 255;  // left of the core
  m[6 * w + 10] = m[5 * w + 10] = m[5 * w + 11] = m[4 * w + 11] = m[4 * w + 12] = 255;
  for (int x = 13; x < 20; ++x) m[3 * w + x] = 255;
  const std::vector<SkeletonPiece> pieces =
      TraceSkeleton(m.data(), nullptr, w, h, w, 0, 0, 10, 0, 30, h);
  // One piece joins the open pixel (10, 6) to the end (19, 3) — not a loop back to the open
  // pixel; the staircase may leave a spur of at most two pixels (dropped as a polyline).
  ASSERT_GE(pieces.size(), 1u);
  size_t main = 0;
  for (size_t i = 0; i < pieces.size(); ++i) {
    EXPECT_FALSE(pieces[i].closed);
    if (pieces[i].pixels.size() > pieces[main].pixels.size()) main = i;
  }
  const auto& p = pieces[main].pixels;
  EXPECT_NE(p.front(), p.back());
  EXPECT_TRUE((p.front()[0] == 10 && p.back()[0] == 19) ||
              (p.front()[0] == 19 && p.back()[0] == 10));
  for (size_t i = 0; i < pieces.size(); ++i) {
    if (i != main) {
      EXPECT_LE(pieces[i].pixels.size(), 2u);
    }
  }
}

}  // namespace
}  // namespace soffit
