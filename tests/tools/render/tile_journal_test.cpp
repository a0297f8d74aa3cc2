// TileJournal: tiles come back bit-exactly after a reopen; a torn last record costs that tile
// only; another render's journal is discarded; a corrupted payload is not returned.
#include "tools/render/tile_journal.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

namespace soffit {
namespace {

namespace fs = std::filesystem;

std::vector<uint8_t> Tile(int seed, size_t bytes) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> t(bytes);
  // Texture-like: smooth plus noise, so zstd has something to do but not everything.
  for (size_t i = 0; i < bytes; ++i) t[i] = static_cast<uint8_t>((i / 7) % 200 + rng() % 40);
  return t;
}

class TileJournalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = fs::path(::testing::TempDir()) /
            ("soffit_journal_" + std::to_string(::getpid()) + ".journal");
    fs::remove(path_);
  }
  void TearDown() override { fs::remove(path_); }
  fs::path path_;
};

TEST_F(TileJournalTest, TilesSurviveReopenBitExactly) {
  const size_t bytes = 64 * 64 * 4;
  {
    auto j = TileJournal::Open(path_, 42).value();
    EXPECT_EQ(j->recovered(), 0);
    for (int i : {0, 3, 7, 8}) ASSERT_TRUE(j->Put(i, Tile(i, bytes).data(), bytes).ok());
    std::vector<uint8_t> out(bytes);
    ASSERT_TRUE(j->Get(3, out.data(), bytes));
    EXPECT_EQ(out, Tile(3, bytes));
  }
  auto j = TileJournal::Open(path_, 42).value();
  EXPECT_EQ(j->recovered(), 4);
  std::vector<uint8_t> out(bytes);
  for (int i : {0, 3, 7, 8}) {
    ASSERT_TRUE(j->Get(i, out.data(), bytes)) << i;
    EXPECT_EQ(out, Tile(i, bytes)) << i;
  }
  EXPECT_FALSE(j->Get(1, out.data(), bytes));          // never journalled
  EXPECT_FALSE(j->Get(3, out.data(), bytes / 2));      // wrong size: not this render's tile
  ASSERT_TRUE(j->Remove().ok());
  EXPECT_FALSE(fs::exists(path_));
}

TEST_F(TileJournalTest, TornTailCostsOnlyTheLastTile) {
  const size_t bytes = 32 * 32 * 4;
  {
    auto j = TileJournal::Open(path_, 7).value();
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(j->Put(i, Tile(i, bytes).data(), bytes).ok());
  }
  // The process died in the middle of the last write.
  fs::resize_file(path_, fs::file_size(path_) - 10);
  {
    auto j = TileJournal::Open(path_, 7).value();
    EXPECT_EQ(j->recovered(), 4);
    std::vector<uint8_t> out(bytes);
    EXPECT_FALSE(j->Get(4, out.data(), bytes));
    ASSERT_TRUE(j->Get(2, out.data(), bytes));
    EXPECT_EQ(out, Tile(2, bytes));
    // Appending after the cut works, and the new tile is found on the next open.
    ASSERT_TRUE(j->Put(4, Tile(4, bytes).data(), bytes).ok());
  }
  auto j = TileJournal::Open(path_, 7).value();
  EXPECT_EQ(j->recovered(), 5);
}

TEST_F(TileJournalTest, AnotherRendersJournalIsDiscarded) {
  const size_t bytes = 16 * 16 * 4;
  {
    auto j = TileJournal::Open(path_, 1).value();
    ASSERT_TRUE(j->Put(0, Tile(0, bytes).data(), bytes).ok());
  }
  auto j = TileJournal::Open(path_, 2).value();
  EXPECT_EQ(j->recovered(), 0);
  std::vector<uint8_t> out(bytes);
  EXPECT_FALSE(j->Get(0, out.data(), bytes));
}

TEST_F(TileJournalTest, CorruptPayloadIsNotReturned) {
  const size_t bytes = 16 * 16 * 4;
  {
    auto j = TileJournal::Open(path_, 9).value();
    ASSERT_TRUE(j->Put(0, Tile(0, bytes).data(), bytes).ok());
    ASSERT_TRUE(j->Put(1, Tile(1, bytes).data(), bytes).ok());
  }
  // Flip a byte inside the first record's payload (after the 16-byte file header and the
  // 24-byte record header): that record and everything after it are dropped on open.
  {
    std::fstream f(path_, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(16 + 24 + 5);
    const char c = static_cast<char>(f.get());
    f.seekp(16 + 24 + 5);
    f.put(static_cast<char>(c ^ 0x5a));
  }
  auto j = TileJournal::Open(path_, 9).value();
  EXPECT_EQ(j->recovered(), 0);
  std::vector<uint8_t> out(bytes);
  EXPECT_FALSE(j->Get(0, out.data(), bytes));
}

}  // namespace
}  // namespace soffit
