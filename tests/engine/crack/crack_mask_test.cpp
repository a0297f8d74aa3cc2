// The crack mask: segments drawn at their width, and a clean-up of a window that is exact in
// the window's interior (a tiled mask equals the whole one).
#include "engine/crack/crack_mask.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace soffit {
namespace {

TEST(CrackMaskTest, DrawsASegmentAtItsWidth) {
  std::vector<uint8_t> m(40 * 40, 0);
  CrackSegment s{0, 7, 14, 7};
  DrawCrackSegment(s, 3.f, 10, 10, 0, 0, m.data(), 40, 40, 40);
  // Rows 16..18 (7 +- 1.5 around canvas row 17), columns 9..25 (end caps of radius 1.5).
  int lit = 0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 40; ++x) {
      if (m[y * 40 + x]) {
        ++lit;
        EXPECT_GE(y, 16);
        EXPECT_LE(y, 18);
      }
    }
  }
  EXPECT_EQ(m[17 * 40 + 10], 255);
  EXPECT_EQ(m[17 * 40 + 24], 255);
  EXPECT_EQ(m[17 * 40 + 26], 0);
  EXPECT_GE(lit, 15 * 3);
  // A window offset from the canvas sees the same pixels.
  std::vector<uint8_t> w(20 * 20, 0);
  DrawCrackSegment(s, 3.f, 10, 10, 12, 8, w.data(), 20, 20, 20);
  for (int y = 0; y < 20; ++y) {
    for (int x = 0; x < 20; ++x) ASSERT_EQ(w[y * 20 + x], m[(y + 8) * 40 + x + 12]);
  }
}

TEST(CrackMaskTest, RemovesShortComponentsAndClosesGaps) {
  const int n = 80;
  std::vector<uint8_t> m(n * n, 0);
  for (int x = 5; x < 35; ++x) m[20 * n + x] = 255;  // long
  m[20 * n + 36] = 0;
  for (int x = 37; x < 60; ++x) m[20 * n + x] = 255;  // a 2-px gap the closing bridges
  for (int x = 10; x < 20; ++x) m[60 * n + x] = 255;  // short: dropped
  CleanCrackMask(m.data(), n, n, n, CrackMaskOptions{}, WindowEdges{});
  EXPECT_EQ(m[20 * n + 35], 255);
  EXPECT_EQ(m[20 * n + 36], 255);
  EXPECT_EQ(m[60 * n + 15], 0);
  EXPECT_EQ(m[20 * n + 50], 255);
}

TEST(CrackMaskTest, TiledCleanUpEqualsWholeCleanUp) {
  const int w = 400, h = 300;
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<uint8_t> raw(w * h, 0);
  // Random short and long strokes.
  for (int i = 0; i < 120; ++i) {
    const float x0 = u(rng) * w, y0 = u(rng) * h;
    const float len = 3 + u(rng) * 60, a = u(rng) * 6.28f;
    CrackSegment s{0, 0, len * std::cos(a), len * std::sin(a)};
    DrawCrackSegment(s, 1 + 3 * u(rng), static_cast<int64_t>(x0), static_cast<int64_t>(y0), 0, 0,
                     raw.data(), w, h, w);
  }
  const CrackMaskOptions o;
  std::vector<uint8_t> whole = raw;
  CleanCrackMask(whole.data(), w, h, w, o, WindowEdges{});
  const int halo = o.CleanupHalo();
  const int tile = 64;
  for (int ty = 0; ty < h; ty += tile) {
    for (int tx = 0; tx < w; tx += tile) {
      const int x0 = std::max(0, tx - halo), y0 = std::max(0, ty - halo);
      const int x1 = std::min(w, tx + tile + halo), y1 = std::min(h, ty + tile + halo);
      std::vector<uint8_t> win((x1 - x0) * (y1 - y0));
      for (int y = y0; y < y1; ++y) {
        std::copy(raw.begin() + y * w + x0, raw.begin() + y * w + x1,
                  win.begin() + (y - y0) * (x1 - x0));
      }
      WindowEdges e{x0 == 0, y0 == 0, x1 == w, y1 == h};
      CleanCrackMask(win.data(), x1 - x0, y1 - y0, x1 - x0, o, e);
      for (int y = ty; y < std::min(h, ty + tile); ++y) {
        for (int x = tx; x < std::min(w, tx + tile); ++x) {
          ASSERT_EQ(win[(y - y0) * (x1 - x0) + x - x0], whole[y * w + x]) << x << "," << y;
        }
      }
    }
  }
}

}  // namespace
}  // namespace soffit
