#include "tiles/tile_cache.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "io/process_memory.h"

namespace soffit {
namespace {

constexpr int64_t kTileBytes = 4096;

std::unique_ptr<TileCache> MakeCache(int64_t budget, int64_t disk_limit = -1,
                                     TileCompression compression = TileCompression::kNone,
                                     bool return_freed = true) {
  TileCacheOptions options;
  options.budget_bytes = budget;
  options.return_freed = return_freed;
  options.store.scratch_dir = std::filesystem::temp_directory_path() / "soffit-tile-cache-test";
  options.store.disk_limit_bytes = disk_limit;
  options.store.compression = compression;
  std::filesystem::create_directories(options.store.scratch_dir);
  Result<std::unique_ptr<TileCache>> cache = TileCache::Create(options);
  EXPECT_TRUE(cache.ok()) << cache.status().message();
  return std::move(cache).value();
}

// The deterministic content the test loader gives a tile: a function of the key only.
uint32_t Word(TileKey key, size_t i, uint32_t version = 0) {
  return static_cast<uint32_t>(TileKeyHash::Mix(key.Pack() ^ (uint64_t{version} << 40)) + i);
}

void FillPattern(TileKey key, std::span<std::byte> pixels, uint32_t version = 0) {
  for (size_t i = 0; i < pixels.size() / 4; ++i) {
    uint32_t w = Word(key, i, version);
    std::memcpy(pixels.data() + 4 * i, &w, 4);
  }
}

bool HasPattern(TileKey key, std::span<const std::byte> pixels, uint32_t version = 0) {
  for (size_t i = 0; i < pixels.size() / 4; ++i) {
    uint32_t w;
    std::memcpy(&w, pixels.data() + 4 * i, 4);
    if (w != Word(key, i, version)) return false;
  }
  return true;
}

uint32_t AddPatternLayer(TileCache& cache, std::atomic<int>* fills = nullptr) {
  TileLayerOptions layer;
  layer.name = "pattern";
  layer.tile_bytes = kTileBytes;
  layer.fill = [fills](TileKey key, std::span<std::byte> pixels) {
    if (fills != nullptr) ++*fills;
    FillPattern(key, pixels);
    return Status::Ok();
  };
  Result<uint32_t> id = cache.RegisterLayer(std::move(layer));
  EXPECT_TRUE(id.ok());
  return *id;
}

uint32_t AddZeroLayer(TileCache& cache) {
  Result<uint32_t> id = cache.RegisterLayer({"zero", kTileBytes, nullptr});
  EXPECT_TRUE(id.ok());
  return *id;
}

TEST(TileCacheTest, BudgetHonouredUnderRandomMultithreadedWorkload) {
  constexpr int kThreads = 8;
  constexpr int kMaxPinsPerThread = 3;
  constexpr int64_t kBudget = 32 * kTileBytes;
  auto cache = MakeCache(kBudget);
  const uint32_t shared = AddPatternLayer(*cache);  // read by everyone, filled on demand
  const uint32_t owned = AddZeroLayer(*cache);      // written: each thread its own tiles
  std::atomic<int> errors{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      std::mt19937 rng(1234 + t);
      std::map<uint32_t, uint32_t> versions;  // this thread's tiles of `owned`
      std::vector<TileHandle> pins;
      for (int op = 0; op < 20000; ++op) {
        if (pins.size() == kMaxPinsPerThread || (!pins.empty() && rng() % 2)) {
          pins.erase(pins.begin() + static_cast<long>(rng() % pins.size()));
        }
        if (rng() % 3 != 0) {
          TileKey key{shared, 0, static_cast<uint32_t>(rng() % 40),
                      static_cast<uint32_t>(rng() % 5)};
          Result<TileHandle> h = cache->Acquire(key, TileAccess::kRead);
          if (!h.ok() || !HasPattern(key, h->bytes())) ++errors;
          if (h.ok()) pins.push_back(std::move(h).value());
        } else {
          const auto tx = static_cast<uint32_t>(rng() % 20);
          TileKey key{owned, 0, tx, static_cast<uint32_t>(t)};
          Result<TileHandle> h = cache->Acquire(key, TileAccess::kWrite);
          if (!h.ok()) {
            ++errors;
            continue;
          }
          auto it = versions.find(tx);
          if (it == versions.end()) {
            bool zero = true;
            for (std::byte b : h->bytes()) zero = zero && b == std::byte{0};
            if (!zero) ++errors;
          } else if (!HasPattern(key, h->bytes(), it->second)) {
            ++errors;
          }
          const uint32_t version = it == versions.end() ? 1 : it->second + 1;
          FillPattern(key, h->mutable_bytes(), version);
          versions[tx] = version;
          pins.push_back(std::move(h).value());
        }
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(errors.load(), 0);
  const TileCacheStats stats = cache->stats();
  SCOPED_TRACE(stats.ToString());
  std::printf("%s\n", stats.ToString().c_str());
  EXPECT_LE(stats.peak_bytes, kBudget + kThreads * kMaxPinsPerThread * kTileBytes);
  EXPECT_LE(stats.bytes_held, kBudget);
  EXPECT_EQ(stats.pinned_bytes, 0);
  EXPECT_GT(stats.evictions, 0);
  EXPECT_GT(stats.dirty_evictions, 0);
  EXPECT_GT(stats.bytes_reread, 0);
}

TEST(TileCacheTest, PinnedTilesAreNeverEvicted) {
  std::atomic<int> fills{0};
  auto cache = MakeCache(4 * kTileBytes);
  const uint32_t layer = AddPatternLayer(*cache, &fills);
  const TileKey pinned_key{layer, 0, 1000, 0};
  Result<TileHandle> pinned = cache->Acquire(pinned_key, TileAccess::kWrite);
  ASSERT_TRUE(pinned.ok());
  FillPattern(pinned_key, pinned->mutable_bytes(), 7);
  const std::byte* address = pinned->data();
  for (uint32_t round = 0; round < 3; ++round) {
    for (uint32_t i = 0; i < 50; ++i) {
      ASSERT_TRUE(cache->Acquire(TileKey{layer, 0, i, round}, TileAccess::kRead).ok());
    }
  }
  EXPECT_EQ(pinned->data(), address);
  EXPECT_TRUE(HasPattern(pinned_key, pinned->bytes(), 7));
  EXPECT_EQ(fills.load(), 1 + 150);
  EXPECT_EQ(cache->stats().dirty_evictions, 0);  // the only dirty tile was pinned throughout
  // Re-acquiring hits the same resident tile.
  Result<TileHandle> again = cache->Acquire(pinned_key, TileAccess::kRead);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->data(), address);
}

TEST(TileCacheTest, OvershootsOnlyByPinnedTilesWhenEverythingIsPinned) {
  auto cache = MakeCache(2 * kTileBytes);
  const uint32_t layer = AddZeroLayer(*cache);
  std::vector<TileHandle> pins;
  for (uint32_t i = 0; i < 5; ++i) {
    Result<TileHandle> h = cache->Acquire(TileKey{layer, 0, i, 0}, TileAccess::kRead);
    ASSERT_TRUE(h.ok());
    pins.push_back(std::move(h).value());
    EXPECT_LE(cache->bytes_held(), cache->pinned_bytes());
  }
  EXPECT_EQ(cache->stats().overshoots, 3);
  pins.clear();
  // The next allocation brings the cache back under budget.
  ASSERT_TRUE(cache->Acquire(TileKey{layer, 0, 99, 0}, TileAccess::kRead).ok());
  EXPECT_LE(cache->bytes_held(), 2 * kTileBytes);
}

class DirtyTiles : public ::testing::TestWithParam<TileCompression> {};

TEST_P(DirtyTiles, SurviveEvictionBitExactly) {
  auto cache = MakeCache(4 * kTileBytes, -1, GetParam());
  std::atomic<int> fills{0};
  const uint32_t layer = AddPatternLayer(*cache, &fills);
  for (uint32_t i = 0; i < 64; ++i) {
    const TileKey key{layer, 3, i % 8, i / 8};
    Result<TileHandle> h = cache->Acquire(key, TileAccess::kOverwrite);
    ASSERT_TRUE(h.ok());
    if (i % 5 == 0) {
      std::memset(h->mutable_data(), 0, kTileBytes);  // the store keeps zero tiles specially
    } else {
      FillPattern(key, h->mutable_bytes(), 100 + i);
    }
  }
  EXPECT_EQ(fills.load(), 0);  // kOverwrite never fills
  for (uint32_t i = 0; i < 64; ++i) {
    const TileKey key{layer, 3, i % 8, i / 8};
    Result<TileHandle> h = cache->Acquire(key, TileAccess::kRead);
    ASSERT_TRUE(h.ok());
    if (i % 5 == 0) {
      EXPECT_EQ(h->bytes()[0], std::byte{0});
      EXPECT_EQ(h->bytes()[kTileBytes - 1], std::byte{0});
    } else {
      EXPECT_TRUE(HasPattern(key, h->bytes(), 100 + i)) << key;
    }
  }
  EXPECT_EQ(fills.load(), 0);  // read back from the store, never re-created
  const TileCacheStats stats = cache->stats();
  EXPECT_GE(stats.dirty_evictions, 60);
  EXPECT_GE(stats.bytes_reread, 60 * kTileBytes);
  EXPECT_LE(stats.peak_bytes, 4 * kTileBytes);
}

INSTANTIATE_TEST_SUITE_P(Compression, DirtyTiles,
                         ::testing::Values(TileCompression::kNone, TileCompression::kZstd),
                         [](const auto& p) {
                           return p.param == TileCompression::kNone ? "Raw" : "Zstd";
                         });

TEST(TileCacheTest, CleanTilesAreDroppedAndRefilled) {
  std::atomic<int> fills{0};
  auto cache = MakeCache(4 * kTileBytes);
  const uint32_t layer = AddPatternLayer(*cache, &fills);
  for (int round = 0; round < 2; ++round) {
    for (uint32_t i = 0; i < 16; ++i) {
      const TileKey key{layer, 0, i, 0};
      Result<TileHandle> h = cache->Acquire(key, TileAccess::kRead);
      ASSERT_TRUE(h.ok());
      EXPECT_TRUE(HasPattern(key, h->bytes()));
    }
  }
  EXPECT_EQ(fills.load(), 32);
  EXPECT_EQ(cache->stats().bytes_spilled, 0);
  EXPECT_EQ(cache->store().disk_bytes(), 0);
}

TEST(TileCacheTest, ConcurrentLoadsOfOneKeyLoadItOnce) {
  auto cache = MakeCache(64 * kTileBytes);
  std::atomic<int> fills{0};
  TileLayerOptions slow;
  slow.name = "slow";
  slow.tile_bytes = kTileBytes;
  slow.fill = [&](TileKey key, std::span<std::byte> pixels) {
    ++fills;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    FillPattern(key, pixels);
    return Status::Ok();
  };
  const uint32_t layer = *cache->RegisterLayer(std::move(slow));
  const TileKey key{layer, 0, 5, 5};
  std::vector<std::thread> threads;
  std::atomic<int> good{0};
  std::vector<const std::byte*> addresses(8);
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      Result<TileHandle> h = cache->Acquire(key, TileAccess::kRead);
      if (h.ok() && HasPattern(key, h->bytes())) ++good;
      addresses[t] = h.ok() ? h->data() : nullptr;
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(fills.load(), 1);
  EXPECT_EQ(good.load(), 8);
  for (const std::byte* a : addresses) EXPECT_EQ(a, addresses[0]);
  const TileCacheStats stats = cache->stats();
  EXPECT_EQ(stats.misses, 1);
  EXPECT_EQ(stats.hits, 7);
}

TEST(TileCacheTest, FailedFillIsReportedToEveryRequesterOnce) {
  auto cache = MakeCache(8 * kTileBytes);
  std::atomic<int> fills{0};
  TileLayerOptions broken;
  broken.name = "broken";
  broken.tile_bytes = kTileBytes;
  broken.fill = [&](TileKey key, std::span<std::byte>) {
    ++fills;
    return Status::Invalid("img_0042.jpg: corrupt JPEG data (tile " + key.ToString() + ")");
  };
  const uint32_t layer = *cache->RegisterLayer(std::move(broken));
  for (int i = 0; i < 3; ++i) {
    Result<TileHandle> h = cache->Acquire(TileKey{layer, 0, 1, 2}, TileAccess::kRead);
    ASSERT_FALSE(h.ok());
    EXPECT_EQ(h.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(h.status().message().find("img_0042.jpg"), std::string::npos);
  }
  EXPECT_EQ(fills.load(), 1);
  EXPECT_EQ(cache->bytes_held(), 0);
  EXPECT_EQ(cache->pinned_bytes(), 0);
}

TEST(TileCacheTest, FullScratchIsAnErrorNamingTheFolder) {
  // Room for 2 tiles in memory and 3 on disk: the 6th dirty tile cannot be made room for.
  auto cache = MakeCache(2 * kTileBytes, /*disk_limit=*/3 * kTileBytes);
  const uint32_t layer = AddZeroLayer(*cache);
  Status failure;
  uint32_t written = 0;
  for (uint32_t i = 0; i < 10 && failure.ok(); ++i) {
    Result<TileHandle> h = cache->Acquire(TileKey{layer, 0, i, 0}, TileAccess::kWrite);
    if (!h.ok()) {
      failure = h.status();
      break;
    }
    FillPattern(h->key(), h->mutable_bytes(), 1);
    ++written;
  }
  ASSERT_FALSE(failure.ok());
  EXPECT_EQ(written, 5u);
  EXPECT_EQ(failure.code(), StatusCode::kIoError);
  EXPECT_NE(failure.message().find(cache->store().folder().string()), std::string::npos)
      << failure.message();
  // Nothing was lost: every tile written is still readable, from memory or the store.
  for (uint32_t i = 0; i < written; ++i) {
    const TileKey key{layer, 0, i, 0};
    Result<TileHandle> h = cache->Acquire(key, TileAccess::kRead);
    if (h.ok()) {
      EXPECT_TRUE(HasPattern(key, h->bytes(), 1)) << key;
    } else {
      EXPECT_EQ(h.status().code(), StatusCode::kIoError);  // no room to bring it back
    }
  }
  EXPECT_LE(cache->stats().store.disk_bytes, 3 * kTileBytes);
}

TEST(TileCacheTest, DropLayerFreesMemoryAndDisk) {
  auto cache = MakeCache(4 * kTileBytes);
  const uint32_t a = AddZeroLayer(*cache);
  const uint32_t b = AddPatternLayer(*cache);
  for (uint32_t i = 0; i < 12; ++i) {
    Result<TileHandle> h = cache->Acquire(TileKey{a, 0, i, 0}, TileAccess::kWrite);
    ASSERT_TRUE(h.ok());
    FillPattern(h->key(), h->mutable_bytes(), 3);
  }
  ASSERT_TRUE(cache->Acquire(TileKey{b, 0, 0, 0}, TileAccess::kRead).ok());
  EXPECT_GT(cache->store().disk_bytes(), 0);
  {
    Result<TileHandle> held = cache->Acquire(TileKey{a, 0, 11, 0}, TileAccess::kRead);
    ASSERT_TRUE(held.ok());
  }
  ASSERT_TRUE(cache->DropLayer(a).ok());
  EXPECT_EQ(cache->store().disk_bytes(), 0);
  EXPECT_EQ(cache->bytes_held(), kTileBytes);  // layer b's tile
  EXPECT_FALSE(cache->Acquire(TileKey{a, 0, 0, 0}, TileAccess::kRead).ok());
  // The id comes back, with fresh (zero) tiles.
  const uint32_t c = AddZeroLayer(*cache);
  EXPECT_EQ(c, a);
  Result<TileHandle> fresh = cache->Acquire(TileKey{c, 0, 3, 0}, TileAccess::kRead);
  ASSERT_TRUE(fresh.ok());
  EXPECT_EQ(fresh->bytes()[0], std::byte{0});
}

#if defined(__GLIBC__)

// Tiles of two sizes interleaved on the heap, then the smaller ones dropped and 22.5 MiB of
// larger ones made: how much RSS grows. The holes are too small for the larger tiles, so
// unless the cache hands freed pages back ("Freed memory", tile_cache.h) they stay resident
// beside the new tiles.
int64_t GrowthAfterHoles(bool return_freed) {
  constexpr int64_t kMiB = int64_t{1} << 20;
  auto cache = MakeCache(64 * kMiB, -1, TileCompression::kNone, return_freed);
  auto layer = [&](int64_t bytes) {
    Result<uint32_t> id = cache->RegisterLayer({"sized", bytes, nullptr});
    EXPECT_TRUE(id.ok());
    return *id;
  };
  const uint32_t small = layer(48 << 10), large = layer(80 << 10);
  for (uint32_t i = 0; i < 480; ++i) {
    for (uint32_t id : {small, large}) {
      Result<TileHandle> h = cache->Acquire(TileKey{id, 0, i, 0}, TileAccess::kWrite);
      EXPECT_TRUE(h.ok());
      if (!h.ok()) return -1;
      std::memset(h->mutable_bytes().data(), 1, h->mutable_bytes().size());
    }
  }
  const int64_t before = ResidentBytes();
  EXPECT_GT(before, 0);
  EXPECT_TRUE(cache->DropLayer(small).ok());  // 22.5 MiB of 48 KiB holes
  const uint32_t larger = layer(96 << 10);
  for (uint32_t i = 0; i < 240; ++i) {  // 22.5 MiB more, within the budget: nothing evicted
    Result<TileHandle> h = cache->Acquire(TileKey{larger, 0, i, 0}, TileAccess::kWrite);
    EXPECT_TRUE(h.ok());
    if (!h.ok()) return -1;
    std::memset(h->mutable_bytes().data(), 2, h->mutable_bytes().size());
  }
  EXPECT_EQ(cache->stats().evictions, 0);
  return ResidentBytes() - before;
}

TEST(TileCacheTest, FreedTileMemoryGoesBackToTheSystem) {
  // Kept, the holes would add their 22.5 MiB to the new tiles' 22.5 MiB.
  EXPECT_LT(GrowthAfterHoles(true), 11 << 20);
}

// With return_freed off (soffit blend keeps its heap for reuse) the holes stay.
TEST(TileCacheTest, FreedTileMemoryStaysWhenTheCallerKeepsItsHeap) {
  EXPECT_GT(GrowthAfterHoles(false), 16 << 20);
}
#endif

TEST(TileCacheTest, DropLayerRefusesWhileATileIsPinned) {
  auto cache = MakeCache(4 * kTileBytes);
  const uint32_t a = AddZeroLayer(*cache);
  Result<TileHandle> held = cache->Acquire(TileKey{a, 0, 0, 0}, TileAccess::kRead);
  ASSERT_TRUE(held.ok());
  Status s = cache->DropLayer(a);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kInternal);
  EXPECT_NE(s.message().find("L0/z0/(0,0)"), std::string::npos) << s.message();
}

TEST(TileCacheTest, UnregisteredLayerAndBadOptionsAreErrors) {
  auto cache = MakeCache(kTileBytes);
  EXPECT_FALSE(cache->Acquire(TileKey{9, 0, 0, 0}, TileAccess::kRead).ok());
  EXPECT_FALSE(cache->RegisterLayer({"empty", 0, nullptr}).ok());
  TileCacheOptions bad;
  bad.budget_bytes = -1;
  EXPECT_FALSE(TileCache::Create(bad).ok());
}

TEST(TileCacheTest, StatsPrintOneLine) {
  auto cache = MakeCache(2 * kTileBytes);
  const uint32_t layer = AddPatternLayer(*cache);
  for (uint32_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(cache->Acquire(TileKey{layer, 0, i, 0}, TileAccess::kRead).ok());
  }
  const std::string line = cache->stats().ToString();
  EXPECT_EQ(line.find('\n'), std::string::npos);
  EXPECT_NE(line.find("4 misses"), std::string::npos) << line;
  EXPECT_NE(line.find("2 evictions"), std::string::npos) << line;
}

}  // namespace
}  // namespace soffit
