#include "tiles/tiled_canvas.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <filesystem>
#include <random>
#include <thread>
#include <vector>

namespace soffit {
namespace {

std::unique_ptr<TileCache> MakeCache(int64_t budget) {
  TileCacheOptions options;
  options.budget_bytes = budget;
  options.store.scratch_dir = std::filesystem::temp_directory_path() / "soffit-canvas-test";
  options.store.disk_limit_bytes = -1;
  std::filesystem::create_directories(options.store.scratch_dir);
  Result<std::unique_ptr<TileCache>> cache = TileCache::Create(options);
  EXPECT_TRUE(cache.ok()) << cache.status().message();
  return std::move(cache).value();
}

std::unique_ptr<TiledCanvas> MakeCanvas(TileCache* cache, int64_t w, int64_t h, int channels,
                                        SampleType sample, int tile_size, TileFillFn fill = {}) {
  CanvasSpec spec;
  spec.width = w;
  spec.height = h;
  spec.channels = channels;
  spec.sample = sample;
  spec.tile_size = tile_size;
  spec.name = "test canvas";
  Result<std::unique_ptr<TiledCanvas>> canvas = TiledCanvas::Create(cache, spec, std::move(fill));
  EXPECT_TRUE(canvas.ok()) << canvas.status().message();
  return std::move(canvas).value();
}

// A plain in-memory image to compare the canvas with.
struct Image {
  int64_t w, h, bpp;
  std::vector<std::byte> bytes;
  Image(int64_t w_, int64_t h_, int64_t bpp_)
      : w(w_), h(h_), bpp(bpp_), bytes(static_cast<size_t>(w_ * h_ * bpp_)) {}
  std::byte* at(int64_t x, int64_t y) { return bytes.data() + (y * w + x) * bpp; }
};

Image Noise(int64_t w, int64_t h, int64_t bpp, uint32_t seed) {
  Image img(w, h, bpp);
  std::mt19937 rng(seed);
  for (auto& b : img.bytes) b = static_cast<std::byte>(rng() & 0xff);
  return img;
}

std::string SampleName(const ::testing::TestParamInfo<SampleType>& p) {
  return p.param == SampleType::kUint8    ? "Uint8"
         : p.param == SampleType::kUint16 ? "Uint16"
                                          : "Float32";
}

class CanvasRegions : public ::testing::TestWithParam<SampleType> {};

TEST_P(CanvasRegions, ReadAndWriteAcrossTileBorders) {
  // Tiny tiles and a budget of a few tiles: rectangles cross many borders and tiles spill.
  auto cache = MakeCache(6 * 16 * 16 * 3 * 4);
  const int64_t w = 100, h = 77;
  auto canvas = MakeCanvas(cache.get(), w, h, 3, GetParam(), 16);
  const int64_t bpp = canvas->bytes_per_pixel();
  Image reference(w, h, bpp);  // a fresh canvas reads as zeros
  std::mt19937 rng(42);
  for (int i = 0; i < 300; ++i) {
    const int64_t x = rng() % w, y = rng() % h;
    const int64_t rw = 1 + rng() % (w - x), rh = 1 + rng() % (h - y);
    if (i % 2 == 0) {
      Image patch = Noise(rw, rh, bpp, 1000 + i);
      ASSERT_TRUE(canvas->Write(x, y, rw, rh, patch.bytes.data()).ok());
      for (int64_t yy = 0; yy < rh; ++yy) {
        std::memcpy(reference.at(x, y + yy), patch.at(0, yy), static_cast<size_t>(rw * bpp));
      }
    } else {
      // Read into a strided buffer with a guard column to catch overruns.
      const int64_t stride = (rw + 1) * bpp;
      std::vector<std::byte> out(static_cast<size_t>(stride * rh), std::byte{0xee});
      ASSERT_TRUE(canvas->Read(x, y, rw, rh, out.data(), stride).ok());
      for (int64_t yy = 0; yy < rh; ++yy) {
        ASSERT_EQ(std::memcmp(out.data() + yy * stride, reference.at(x, y + yy),
                              static_cast<size_t>(rw * bpp)),
                  0)
            << "rect " << rw << "x" << rh << " at (" << x << "," << y << "), row " << yy;
        for (int64_t b = rw * bpp; b < stride; ++b) {
          ASSERT_EQ(out[static_cast<size_t>(yy * stride + b)], std::byte{0xee});
        }
      }
    }
  }
  std::vector<std::byte> all(static_cast<size_t>(w * h * bpp));
  ASSERT_TRUE(canvas->Read(0, 0, w, h, all.data()).ok());
  EXPECT_EQ(all, reference.bytes);
  EXPECT_GT(cache->stats().dirty_evictions, 0);
}

INSTANTIATE_TEST_SUITE_P(Samples, CanvasRegions,
                         ::testing::Values(SampleType::kUint8, SampleType::kUint16,
                                           SampleType::kFloat32),
                         SampleName);

TEST(TiledCanvasTest, RegionsOutsideTheCanvasAreErrors) {
  auto cache = MakeCache(1 << 20);
  auto canvas = MakeCanvas(cache.get(), 50, 40, 1, SampleType::kUint8, 16);
  std::vector<std::byte> buf(64 * 64);
  EXPECT_FALSE(canvas->Read(40, 0, 11, 1, buf.data()).ok());
  EXPECT_FALSE(canvas->Write(-1, 0, 2, 2, buf.data()).ok());
  EXPECT_FALSE(canvas->AcquireTile(4, 0, TileAccess::kRead).ok());
  EXPECT_TRUE(canvas->Read(0, 0, 0, 0, buf.data()).ok());
  EXPECT_EQ(canvas->tiles_x(), 4);
  EXPECT_EQ(canvas->TileWidth(3), 2);
  EXPECT_EQ(canvas->TileHeight(2), 8);
}

TEST(TiledCanvasTest, SpecIsChecked) {
  auto cache = MakeCache(1 << 20);
  CanvasSpec spec;
  spec.width = 10;
  spec.height = 10;
  spec.tile_size = 15;
  EXPECT_FALSE(TiledCanvas::Create(cache.get(), spec).ok());
  spec.tile_size = 16;
  spec.channels = 5;
  EXPECT_FALSE(TiledCanvas::Create(cache.get(), spec).ok());
  spec.channels = 1;
  spec.width = (int64_t{TileKey::kMaxCoord} + 2) * 16;
  EXPECT_FALSE(TiledCanvas::Create(cache.get(), spec).ok());
}

struct HaloCase {
  int64_t x, y, w, h;
};

TEST(TiledCanvasTest, HaloReadsClampOrZeroOutsideTheEdges) {
  auto cache = MakeCache(1 << 20);
  const int64_t w = 37, h = 23;
  auto canvas = MakeCanvas(cache.get(), w, h, 2, SampleType::kUint16, 8);
  const int64_t bpp = canvas->bytes_per_pixel();
  Image img = Noise(w, h, bpp, 5);
  ASSERT_TRUE(canvas->Write(0, 0, w, h, img.bytes.data()).ok());
  const HaloCase cases[] = {
      {-5, -3, 20, 10},  // top-left corner
      {30, 18, 15, 12},  // bottom-right corner
      {-4, -4, 45, 31},  // the whole canvas plus a halo on every side
      {5, 5, 10, 10},    // inside: same as Read
      {-20, 5, 10, 4},   // entirely left
      {50, -30, 6, 7},   // entirely right and above
      {10, 40, 3, 3},    // entirely below
      {-3, 0, 1, 23},    // one column, left of the canvas
  };
  for (const HaloCase& c : cases) {
    for (EdgeMode mode : {EdgeMode::kClamp, EdgeMode::kZero}) {
      std::vector<std::byte> out(static_cast<size_t>(c.w * c.h * bpp), std::byte{0xcd});
      ASSERT_TRUE(canvas->ReadHalo(c.x, c.y, c.w, c.h, mode, out.data()).ok());
      for (int64_t oy = 0; oy < c.h; ++oy) {
        for (int64_t ox = 0; ox < c.w; ++ox) {
          const int64_t sx = c.x + ox, sy = c.y + oy;
          const bool inside = sx >= 0 && sy >= 0 && sx < w && sy < h;
          std::vector<std::byte> expected(static_cast<size_t>(bpp), std::byte{0});
          if (inside || mode == EdgeMode::kClamp) {
            const std::byte* p =
                img.at(std::clamp<int64_t>(sx, 0, w - 1), std::clamp<int64_t>(sy, 0, h - 1));
            expected.assign(p, p + bpp);
          }
          ASSERT_EQ(std::memcmp(out.data() + (oy * c.w + ox) * bpp, expected.data(),
                                static_cast<size_t>(bpp)),
                    0)
              << "halo " << c.w << "x" << c.h << " at (" << c.x << "," << c.y << "), mode "
              << static_cast<int>(mode) << ", pixel (" << ox << "," << oy << ")";
        }
      }
    }
  }
}

TEST(TiledCanvasTest, FillFunctionCreatesTilesOnDemand) {
  auto cache = MakeCache(4 * 16 * 16);
  std::atomic<int> fills{0};
  auto canvas = MakeCanvas(cache.get(), 64, 64, 1, SampleType::kUint8, 16,
                           [&](TileKey key, std::span<std::byte> pixels) {
                             ++fills;
                             std::memset(pixels.data(), static_cast<int>(key.tx * 16 + key.ty),
                                         pixels.size());
                             return Status::Ok();
                           });
  std::vector<std::byte> out(64 * 64);
  ASSERT_TRUE(canvas->Read(0, 0, 64, 64, out.data()).ok());
  for (int64_t y = 0; y < 64; ++y) {
    for (int64_t x = 0; x < 64; ++x) {
      ASSERT_EQ(out[static_cast<size_t>(y * 64 + x)],
                static_cast<std::byte>((x / 16) * 16 + y / 16));
    }
  }
  EXPECT_EQ(fills.load(), 16);
}

TEST(TiledCanvasTest, ParallelDisjointWritersUnderATightBudget) {
  const int ts = 32;
  auto cache = MakeCache(8 * ts * ts * 4);
  const int64_t w = 300, h = 200;
  auto canvas = MakeCanvas(cache.get(), w, h, 1, SampleType::kFloat32, ts);
  // Bands of 7 rows, dealt round robin to plain threads (so ThreadSanitizer sees every
  // synchronisation): most writes cover parts of tiles another thread also writes.
  constexpr int kThreads = 6;
  const int64_t bands = (h + 6) / 7;
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int64_t band = t; band < bands; band += kThreads) {
        const int64_t y0 = band * 7, rows = std::min<int64_t>(7, h - y0);
        std::vector<float> px(static_cast<size_t>(w * rows));
        for (int64_t i = 0; i < w * rows; ++i) px[static_cast<size_t>(i)] = float(y0 * w + i);
        if (!canvas->Write(0, y0, w, rows, px.data()).ok()) ++failures;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  std::vector<float> all(static_cast<size_t>(w * h));
  ASSERT_TRUE(canvas->Read(0, 0, w, h, all.data()).ok());
  for (int64_t i = 0; i < w * h; ++i) ASSERT_EQ(all[static_cast<size_t>(i)], float(i)) << i;
}

TEST(TiledCanvasTest, DestroyingTheCanvasFreesItsLayer) {
  auto cache = MakeCache(2 * 16 * 16);
  {
    auto canvas = MakeCanvas(cache.get(), 64, 64, 1, SampleType::kUint8, 16);
    std::vector<std::byte> ones(64 * 64, std::byte{1});
    ASSERT_TRUE(canvas->Write(0, 0, 64, 64, ones.data()).ok());
    EXPECT_GT(cache->store().disk_bytes(), 0);
  }
  EXPECT_EQ(cache->bytes_held(), 0);
  EXPECT_EQ(cache->store().disk_bytes(), 0);
}

}  // namespace
}  // namespace soffit
