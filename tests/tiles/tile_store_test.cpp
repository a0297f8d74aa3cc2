#include "tiles/tile_store.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <thread>
#include <vector>

namespace soffit {
namespace {

std::filesystem::path ScratchDir() {
  std::filesystem::path dir = std::filesystem::temp_directory_path() / "soffit-tile-store-test";
  std::filesystem::create_directories(dir);
  return dir;
}

std::vector<std::byte> Noise(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::byte> v(n);
  for (auto& b : v) b = static_cast<std::byte>(rng() & 0xff);
  return v;
}

// Compressible but not zero: a gradient.
std::vector<std::byte> Smooth(size_t n, uint32_t seed) {
  std::vector<std::byte> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<std::byte>((i / 64 + seed) & 0xff);
  return v;
}

std::unique_ptr<TileStore> MakeStore(TileCompression compression, int64_t limit = -1) {
  TileStoreOptions options;
  options.scratch_dir = ScratchDir();
  options.compression = compression;
  options.disk_limit_bytes = limit;
  Result<std::unique_ptr<TileStore>> store = TileStore::Create(options);
  EXPECT_TRUE(store.ok()) << store.status().message();
  return std::move(store).value();
}

class TileStoreRoundTrip : public ::testing::TestWithParam<TileCompression> {};

TEST_P(TileStoreRoundTrip, ReadsBackWhatWasWritten) {
  auto store = MakeStore(GetParam());
  const size_t n = 64 * 64 * 3;
  std::vector<std::vector<std::byte>> tiles;
  for (uint32_t i = 0; i < 20; ++i) {
    tiles.push_back(i % 3 == 0   ? Noise(n, i)
                    : i % 3 == 1 ? Smooth(n, i)
                                 : std::vector<std::byte>(n));
    ASSERT_TRUE(store->Write(TileKey{1, 0, i, i / 4}, tiles.back()).ok());
  }
  for (uint32_t i = 0; i < 20; ++i) {
    std::vector<std::byte> back(n, std::byte{0x5a});
    Result<bool> found = store->Read(TileKey{1, 0, i, i / 4}, back);
    ASSERT_TRUE(found.ok()) << found.status().message();
    ASSERT_TRUE(*found);
    EXPECT_EQ(back, tiles[i]) << "tile " << i;
  }
  std::vector<std::byte> back(n);
  Result<bool> missing = store->Read(TileKey{1, 0, 99, 0}, back);
  ASSERT_TRUE(missing.ok());
  EXPECT_FALSE(*missing);
  EXPECT_EQ(store->stats().tiles_stored, 20);
}

TEST_P(TileStoreRoundTrip, RewritesReuseDiskSpace) {
  auto store = MakeStore(GetParam());
  const size_t n = 128 * 128 * 4;
  for (uint32_t i = 0; i < 8; ++i) ASSERT_TRUE(store->Write(TileKey{0, 0, i, 0}, Noise(n, i)).ok());
  const int64_t disk = store->disk_bytes();
  // Rewrite every tile many times with changing contents and sizes: the file must not grow.
  for (uint32_t round = 0; round < 10; ++round) {
    for (uint32_t i = 0; i < 8; ++i) {
      auto data = (round + i) % 2 ? Noise(n, round * 8 + i) : Smooth(n, round);
      ASSERT_TRUE(store->Write(TileKey{0, 0, i, 0}, data).ok());
      std::vector<std::byte> back(n);
      ASSERT_TRUE(*store->Read(TileKey{0, 0, i, 0}, back));
      ASSERT_EQ(back, data);
    }
  }
  EXPECT_LE(store->disk_bytes(), disk + int64_t{8} * static_cast<int64_t>(n));
  if (GetParam() == TileCompression::kNone) {
    EXPECT_EQ(store->disk_bytes(), disk);
  }
}

INSTANTIATE_TEST_SUITE_P(Compression, TileStoreRoundTrip,
                         ::testing::Values(TileCompression::kNone, TileCompression::kZstd),
                         [](const auto& p) {
                           return p.param == TileCompression::kNone ? "Raw" : "Zstd";
                         });

TEST(TileStoreTest, ZeroTilesAndZstdSaveDisk) {
  auto raw = MakeStore(TileCompression::kNone);
  auto zstd = MakeStore(TileCompression::kZstd);
  const size_t n = 256 * 256;
  ASSERT_TRUE(raw->Write(TileKey{0, 0, 0, 0}, std::vector<std::byte>(n)).ok());
  EXPECT_EQ(raw->disk_bytes(), 0);  // all-zero: no extent at all
  ASSERT_TRUE(raw->Write(TileKey{0, 0, 1, 0}, Smooth(n, 1)).ok());
  ASSERT_TRUE(zstd->Write(TileKey{0, 0, 1, 0}, Smooth(n, 1)).ok());
  EXPECT_EQ(raw->disk_bytes(), static_cast<int64_t>(n));
  EXPECT_LT(zstd->disk_bytes(), static_cast<int64_t>(n) / 4);
}

TEST(TileStoreTest, DiskLimitIsAnErrorNamingTheFolder) {
  const size_t n = 4096;
  auto store = MakeStore(TileCompression::kNone, /*limit=*/3 * 4096);
  EXPECT_EQ(store->disk_limit_bytes(), 3 * 4096);
  for (uint32_t i = 0; i < 3; ++i) ASSERT_TRUE(store->Write(TileKey{2, 0, i, 0}, Noise(n, i)).ok());
  Status over = store->Write(TileKey{2, 0, 3, 0}, Noise(n, 3));
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.code(), StatusCode::kIoError);
  EXPECT_NE(over.message().find(store->folder().string()), std::string::npos) << over.message();
  EXPECT_NE(over.message().find("limit"), std::string::npos) << over.message();
  EXPECT_LE(store->disk_bytes(), 3 * 4096);
  // Nothing else changed: the stored tiles are intact, and rewriting one in place still works.
  std::vector<std::byte> back(n);
  ASSERT_TRUE(*store->Read(TileKey{2, 0, 1, 0}, back));
  EXPECT_EQ(back, Noise(n, 1));
  EXPECT_TRUE(store->Write(TileKey{2, 0, 1, 0}, Noise(n, 9)).ok());
  EXPECT_FALSE(store->Contains(TileKey{2, 0, 3, 0}));
  // Removing the layer gives the space back.
  ASSERT_TRUE(store->RemoveLayer(2).ok());
  EXPECT_EQ(store->disk_bytes(), 0);
  EXPECT_TRUE(store->Write(TileKey{2, 0, 3, 0}, Noise(n, 3)).ok());
}

TEST(TileStoreTest, DefaultLimitComesFromFreeSpace) {
  auto store = MakeStore(TileCompression::kNone, /*limit=*/0);
  EXPECT_GT(store->disk_limit_bytes(), 0);
}

TEST(TileStoreTest, FolderIsRemovedWithTheStore) {
  std::filesystem::path folder;
  {
    auto store = MakeStore(TileCompression::kNone);
    folder = store->folder();
    ASSERT_TRUE(store->Write(TileKey{5, 1, 2, 3}, Noise(1000, 1)).ok());
    EXPECT_TRUE(std::filesystem::exists(folder / "layer-005.tiles"));
  }
  EXPECT_FALSE(std::filesystem::exists(folder));
}

TEST(TileStoreTest, ConcurrentWritersAndReaders) {
  auto store = MakeStore(TileCompression::kZstd);
  const size_t n = 32 * 32 * 2;
  constexpr int kThreads = 8;
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (uint32_t round = 0; round < 20; ++round) {
        for (uint32_t i = 0; i < 16; ++i) {
          // Each thread owns its keys (the store's contract); layers are shared.
          const TileKey key{i % 3, 0, i, static_cast<uint32_t>(t)};
          auto data = (round % 2) ? Noise(n, round * 131 + i + t) : Smooth(n, round + t);
          if (!store->Write(key, data).ok()) ++failures;
          std::vector<std::byte> back(n);
          Result<bool> found = store->Read(key, back);
          if (!found.ok() || !*found || back != data) ++failures;
        }
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(store->stats().tiles_stored, kThreads * 16);
}

}  // namespace
}  // namespace soffit
