#include "tiles/downsample.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <vector>

namespace soffit {
namespace {

// One source tile (the quad's top-left), src_width x src_height pixels of a ts x ts tile.
template <typename T>
std::vector<T> Reduce(const std::vector<T>& src, int ts, int channels, int64_t sw, int64_t sh,
                      bool alpha) {
  DownsampleQuad quad;
  quad.src[0][0] = reinterpret_cast<const std::byte*>(src.data());
  quad.src_width = sw;
  quad.src_height = sh;
  DownsampleFormat format;
  format.tile_size = ts;
  format.channels = channels;
  format.sample = sizeof(T) == 1             ? SampleType::kUint8
                  : std::is_same_v<T, float> ? SampleType::kFloat32
                                             : SampleType::kUint16;
  format.alpha = alpha;
  std::vector<T> dst(static_cast<size_t>(ts * ts * channels), T{77});
  Downsample2x2(quad, format, reinterpret_cast<std::byte*>(dst.data()), 0, ts);
  return dst;
}

TEST(DownsampleTest, BoxMeanRoundsHalfUp) {
  const int ts = 4;
  std::vector<uint8_t> src(ts * ts, 0);
  // Top-left 2x2: 1, 2, 2, 2 -> 7/4 = 1.75 -> 2.  Next 2x2: 0, 1, 0, 1 -> 0.5 -> 1 (half up).
  src[0] = 1, src[1] = 2, src[ts] = 2, src[ts + 1] = 2;
  src[2] = 0, src[3] = 1, src[ts + 2] = 0, src[ts + 3] = 1;
  std::vector<uint8_t> dst = Reduce(src, ts, 1, 4, 4, false);
  EXPECT_EQ(dst[0], 2);
  EXPECT_EQ(dst[1], 1);
  // The rest of the tile (outside 2x2 output pixels) is zeroed padding.
  EXPECT_EQ(dst[2], 0);
  EXPECT_EQ(dst[ts * 2], 0);
}

TEST(DownsampleTest, OddEdgesReplicateTheLastColumnAndRow) {
  const int ts = 4;
  std::vector<uint16_t> src(ts * ts, 0);
  // A 3x3 level: output is 2x2; pixel (1,1) sees source (2,2) four times.
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 3; ++x) src[y * ts + x] = static_cast<uint16_t>(1000 * (y * 3 + x));
  }
  src[3] = 60000;  // outside the 3x3 level: must never be read
  std::vector<uint16_t> dst = Reduce(src, ts, 1, 3, 3, false);
  EXPECT_EQ(dst[0], (0 + 1000 + 3000 + 4000 + 2) / 4);
  EXPECT_EQ(dst[1], (2000 + 2000 + 5000 + 5000 + 2) / 4);   // column 2 replicated
  EXPECT_EQ(dst[ts], (6000 + 7000 + 6000 + 7000 + 2) / 4);  // row 2 replicated
  EXPECT_EQ(dst[ts + 1], 8000);
}

TEST(DownsampleTest, AlphaWeightingKeepsNoDataFromDarkeningEdges) {
  const int ts = 2;
  // One output pixel from four grey+alpha pixels: two opaque at 200, two no-data at 0.
  std::vector<uint8_t> src = {200, 255, 0, 0, 200, 255, 0, 0};
  std::vector<uint8_t> dst = Reduce(src, ts, 2, 2, 2, true);
  EXPECT_EQ(dst[0], 200);  // not 100
  EXPECT_EQ(dst[1], 128);  // (510 + 2) / 4
  std::vector<uint8_t> plain = Reduce(src, ts, 2, 2, 2, false);
  EXPECT_EQ(plain[0], 100);
  // All no-data: colour 0, alpha 0.
  std::vector<uint8_t> empty = Reduce(std::vector<uint8_t>(8, 0), ts, 2, 2, 2, true);
  EXPECT_EQ(empty[0], 0);
  EXPECT_EQ(empty[1], 0);
  // Equal alphas give exactly the unweighted mean (with its rounding).
  std::vector<uint8_t> even = {1, 90, 2, 90, 2, 90, 2, 90};
  EXPECT_EQ(Reduce(even, ts, 2, 2, 2, true)[0], 2);  // (7 + 2) / 4
}

TEST(DownsampleTest, AlphaWeightedRgbaUint16AndFloat) {
  const int ts = 2;
  std::vector<uint16_t> rgba16 = {65535, 0, 0, 65535, 0, 0,     0, 0,
                                  65535, 0, 0, 65535, 0, 65535, 0, 32768};
  std::vector<uint16_t> d16 = Reduce(rgba16, ts, 4, 2, 2, true);
  // Weights 65535, 0, 65535, 32768: red = 2*65535^2 / 163838, green = 65535*32768 / 163838.
  const uint64_t wsum = 65535 + 65535 + 32768;
  EXPECT_EQ(d16[0], (2 * (2 * uint64_t{65535} * 65535) + wsum) / (2 * wsum));
  EXPECT_EQ(d16[1], (2 * (uint64_t{65535} * 32768) + wsum) / (2 * wsum));
  EXPECT_EQ(d16[3], (wsum + 2) / 4);
  std::vector<float> rgbaf = {1, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1, 0, 0.5f};
  std::vector<float> df = Reduce(rgbaf, ts, 4, 2, 2, true);
  EXPECT_FLOAT_EQ(df[0], 2.0f / 2.5f);
  EXPECT_FLOAT_EQ(df[1], 0.5f / 2.5f);
  EXPECT_FLOAT_EQ(df[3], 2.5f / 4);
}

template <typename T>
void ExpectRandomQuadMatchesPerPixelMean(int channels, int64_t sw, int64_t sh) {
  // Four random tiles, every integer rounding case: each output sample against the plain
  // formula, computed here pixel by pixel.
  const int ts = 32;
  std::mt19937 rng(static_cast<uint32_t>(channels * 1000 + sw));
  std::vector<T> tiles[2][2];
  DownsampleQuad quad;
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 2; ++c) {
      tiles[r][c].resize(static_cast<size_t>(ts * ts * channels));
      for (T& v : tiles[r][c]) v = static_cast<T>(rng());
      quad.src[r][c] = reinterpret_cast<const std::byte*>(tiles[r][c].data());
    }
  }
  quad.src_width = sw;
  quad.src_height = sh;
  DownsampleFormat format;
  format.tile_size = ts;
  format.channels = channels;
  format.sample = sizeof(T) == 1 ? SampleType::kUint8 : SampleType::kUint16;
  std::vector<T> dst(static_cast<size_t>(ts * ts * channels));
  Downsample2x2(quad, format, reinterpret_cast<std::byte*>(dst.data()), 0, ts);
  auto at = [&](int64_t x, int64_t y, int c) -> int64_t {
    x = std::min(x, sw - 1);
    y = std::min(y, sh - 1);
    return tiles[y / ts][x / ts][static_cast<size_t>(((y % ts) * ts + x % ts) * channels + c)];
  };
  for (int64_t y = 0; y < (sh + 1) / 2; ++y) {
    for (int64_t x = 0; x < (sw + 1) / 2; ++x) {
      for (int c = 0; c < channels; ++c) {
        const int64_t want = (at(2 * x, 2 * y, c) + at(2 * x + 1, 2 * y, c) +
                              at(2 * x, 2 * y + 1, c) + at(2 * x + 1, 2 * y + 1, c) + 2) >>
                             2;
        ASSERT_EQ(dst[static_cast<size_t>((y * ts + x) * channels + c)], want)
            << "pixel (" << x << "," << y << ") channel " << c << " of " << channels << ", source "
            << sw << "x" << sh;
      }
    }
  }
}

TEST(DownsampleTest, RandomIntegerQuadsMatchThePerPixelMean) {
  for (int channels = 1; channels <= 4; ++channels) {
    for (const int64_t sw : {64, 63, 33, 32, 31, 2, 1}) {
      ExpectRandomQuadMatchesPerPixelMean<uint8_t>(channels, sw, 64);
      ExpectRandomQuadMatchesPerPixelMean<uint16_t>(channels, sw, 61);
    }
  }
}

TEST(DownsampleTest, QuadOfFourTiles) {
  const int ts = 2;
  std::vector<uint8_t> t00 = {0, 0, 0, 0}, t01 = {4, 4, 4, 4}, t10 = {8, 8, 8, 8},
                       t11 = {12, 12, 12, 12};
  DownsampleQuad quad;
  quad.src[0][0] = reinterpret_cast<const std::byte*>(t00.data());
  quad.src[0][1] = reinterpret_cast<const std::byte*>(t01.data());
  quad.src[1][0] = reinterpret_cast<const std::byte*>(t10.data());
  quad.src[1][1] = reinterpret_cast<const std::byte*>(t11.data());
  quad.src_width = 4;
  quad.src_height = 4;
  DownsampleFormat format;
  format.tile_size = ts;
  format.channels = 1;
  std::vector<uint8_t> dst(4);
  Downsample2x2(quad, format, reinterpret_cast<std::byte*>(dst.data()), 0, 1);
  Downsample2x2(quad, format, reinterpret_cast<std::byte*>(dst.data()), 1, 2);
  EXPECT_EQ(dst, (std::vector<uint8_t>{0, 4, 8, 12}));
}

}  // namespace
}  // namespace soffit
